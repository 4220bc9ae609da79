//! The model file: round trip, every rejection, never a panic.

mod common;
use common::*;
use dynnet::model::write::{state_space_to_bytes, to_bytes, ChannelInfo, EncodeError, ModelInfo};
use dynnet::{
    load, load_state_space, Activation, CurrentUse, HostModel, LayerShape, LoadError, McuModel,
    NetError, RefNetwork, StateSpace, StateSpaceShape,
};
use proptest::prelude::*;

fn info() -> ModelInfo {
    model_info("{\"note\":\"test fixture\"}")
}

/// The deterministic reference model (also the committed fixture).
fn reference_bytes() -> (Vec<f64>, Vec<u8>) {
    let mut rng = Lcg(1);
    let shapes = reference_shape();
    let p = random_params(&mut rng, 3, &shapes, 1.5, true);
    let bytes = to_bytes(3, &shapes, &p, &info()).unwrap();
    (p, bytes)
}

const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/reference.rvnt");

#[test]
fn fixture_is_the_reference_model() {
    let (_, bytes) = reference_bytes();
    if std::env::var_os("UPDATE_FIXTURES").is_some() {
        std::fs::write(FIXTURE, &bytes).unwrap();
    }
    assert_eq!(
        std::fs::read(FIXTURE).unwrap(),
        bytes,
        "run with UPDATE_FIXTURES=1 to regenerate"
    );
}

/// The same reference model as written by version 2 (before the
/// state-space model's linear part): it still loads, with the same
/// parameters.
#[test]
fn a_version_2_file_still_loads() {
    let (p, _) = reference_bytes();
    let v2 = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/reference_v2.rvnt"
    ))
    .unwrap();
    assert_eq!(v2[4], 2, "the fixture is a version-2 file");
    let m = load::<2, 16, 160, 1>(&v2).unwrap();
    assert_eq!(m.meta.version, 2);
    let mut flat = vec![0.0f32; p.len()];
    assert_eq!(m.network.to_flat(&mut flat), Some(p.len()));
    for (a, b) in flat.iter().zip(&p) {
        assert_eq!(a.to_bits(), (*b as f32).to_bits());
    }
}

#[test]
fn round_trip_is_bit_exact() {
    let (p, bytes) = reference_bytes();
    let m = load::<2, 16, 160, 1>(&bytes).unwrap();
    assert_eq!(m.meta.sample_time, 0.1);
    assert_eq!(m.meta.version, dynnet::model::VERSION);
    assert!(m.meta.inputs_are(&["tau_x", "tau_z", "tau_n"]));
    assert!(m.meta.outputs_are(&["u", "v", "w", "p", "q", "r"]));
    assert_eq!(m.meta.notes, "{\"note\":\"test fixture\"}");
    let mut flat = vec![0.0f32; p.len()];
    assert_eq!(m.network.to_flat(&mut flat), Some(p.len()));
    for (a, b) in flat.iter().zip(&p) {
        assert_eq!(a.to_bits(), (*b as f32).to_bits());
    }
    let again = to_bytes(
        3,
        m.network.shapes(),
        &flat.iter().map(|v| *v as f64).collect::<Vec<_>>(),
        &info(),
    )
    .unwrap();
    assert_eq!(again, bytes);
    println!("reference model file: {} bytes", bytes.len());
}

#[test]
fn each_corruption_has_its_own_error() {
    let (p, bytes) = reference_bytes();
    let ld = |b: &[u8]| {
        load::<2, 16, 160, 1>(b)
            .map(|_| ())
            .expect_err(&format!("len {} accepted", b.len()))
    };
    // Wrong magic.
    let mut b = bytes.clone();
    b[0] = b'X';
    assert_eq!(ld(&b), LoadError::BadMagic);
    // Newer version (varint at byte 4).
    let mut b = bytes.clone();
    b[4] = 4;
    assert_eq!(ld(&b), LoadError::UnsupportedVersion { found: 4 });
    b[4] = 0;
    assert_eq!(ld(&b), LoadError::UnsupportedVersion { found: 0 });
    // A flipped bit in the payload.
    let mut b = bytes.clone();
    let mid = b.len() / 2;
    b[mid] ^= 0x10;
    assert_eq!(ld(&b), LoadError::BadCrc);
    // Truncated.
    assert_eq!(ld(&bytes[..bytes.len() - 10]), LoadError::BadCrc);
    assert_eq!(ld(&bytes[..3]), LoadError::Truncated);
    assert_eq!(ld(&[]), LoadError::Truncated);
    // A shape over capacity: 40 hidden neurons into a 16-wide network.
    let wide = [
        LayerShape {
            width: 40,
            order: 2,
            activation: Activation::Tanh,
        },
        LayerShape {
            width: 6,
            order: 2,
            activation: Activation::Linear,
        },
    ];
    let mut rng = Lcg(3);
    let pw = random_params(&mut rng, 3, &wide, 1.0, true);
    let b = to_bytes(3, &wide, &pw, &info()).unwrap();
    assert!(matches!(
        ld(&b),
        LoadError::Network(NetError::LayerWidth {
            layer: 0,
            got: 40,
            ..
        })
    ));
    // ...which a bigger capacity accepts.
    assert!(load::<2, 64, 512, 1>(&b).is_ok());
    // A NaN weight.
    let mut pn = p.clone();
    pn[20] = f64::NAN;
    let b = to_bytes(3, &reference_shape(), &pn, &info()).unwrap();
    assert_eq!(
        ld(&b),
        LoadError::Network(NetError::NonFinite { index: 20 })
    );
    // An unstable filter written by a buggy tool.
    let mut pu = p.clone();
    let k = 18 + 48 + 32; // first section of the first neuron: b0 b1 b2 a1 a2
    pu[k + 3] = -2.5;
    let b = to_bytes(3, &reference_shape(), &pu, &info()).unwrap();
    assert!(matches!(
        ld(&b),
        LoadError::Network(NetError::Unstable {
            layer: 0,
            neuron: 0,
            section: 0
        })
    ));
    // Name count.
    let mut i = info();
    i.inputs.pop();
    assert_eq!(
        ld(&to_bytes(3, &reference_shape(), &p, &i).unwrap()),
        LoadError::NameCount
    );
    // Bad sample time: not a number, or so long that one step of a
    // state-space model could overflow.
    for st in [f32::NAN, 1e30, dynnet::model::MAX_SAMPLE_TIME * 1.01] {
        let mut i = info();
        i.sample_time = st;
        assert_eq!(
            ld(&to_bytes(3, &reference_shape(), &p, &i).unwrap()),
            LoadError::BadSampleTime,
            "{st}"
        );
    }
    let mut i = info();
    i.sample_time = dynnet::model::MAX_SAMPLE_TIME;
    assert!(dynnet::HostModel::load(&to_bytes(3, &reference_shape(), &p, &i).unwrap()).is_ok());
}

#[test]
fn memory_footprint() {
    let net = std::mem::size_of::<RefNetwork<f32>>();
    println!("size_of RefNetwork<f32> = {net} bytes");
    assert!(net <= 4096 - 256, "{net}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..1500)) {
        let _ = load::<2, 16, 160, 1>(&bytes);
    }

    /// Bytes of the message flipped and the CRC written anew, so that a
    /// mutation reaches the checks after the CRC: the loader refuses the
    /// file with an error other than a CRC mismatch, or accepts a model
    /// whose outputs stay finite. A cut file (one or three bytes short,
    /// its CRC not rewritten) is refused.
    #[test]
    fn mutated_files_are_rejected_or_valid(flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..6), cut in 0usize..4) {
        let (_, bytes) = reference_bytes();
        let mut msg = bytes[..bytes.len() - 4].to_vec();
        for (pos, x) in flips {
            let n = msg.len();
            msg[pos % n] ^= x | 1;
        }
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&msg);
        msg.extend_from_slice(&crc.to_le_bytes());
        if cut > 0 {
            prop_assert!(load::<2, 16, 160, 1>(&msg[..msg.len() - cut]).is_err());
        }
        match load::<2, 16, 160, 1>(&msg) {
            Err(e) => prop_assert!(!matches!(e, LoadError::BadCrc), "{e:?}"),
            Ok(m) => {
                // Accepted only if it is a valid, stable model.
                let mut net = m.network;
                let (ni, no) = (net.n_inputs(), net.n_outputs());
                let x = [1.0f32; 16];
                let mut y = [0.0f32; 16];
                for _ in 0..100 {
                    prop_assert!(net.step(&x[..ni], &mut y[..no]).is_ok());
                }
                prop_assert!(y[..no].iter().all(|v| v.is_finite()), "{y:?}");
            }
        }
    }
}

#[test]
fn fuzz_found_model_with_non_finite_outputs_is_now_rejected() {
    // A file from cargo fuzz (CRC-recomputing mode) whose structure is
    // valid but whose outputs overflow: the parameter range checks reject
    // it.
    let bytes = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/fuzz-crash-nonfinite.rvnt"
    ))
    .unwrap();
    let r = load::<2, 16, 160, 1>(&bytes);
    println!("{:?}", r.as_ref().map(|_| ()));
    match r {
        Err(LoadError::Network(NetError::OutOfRange { .. }))
        | Err(LoadError::Network(NetError::BadScale { .. })) => {}
        Err(e) => panic!("unexpected error {e:?}"),
        Ok(m) => {
            let mut net = m.network;
            let mut y = [0.0f32; 16];
            let (ni, no) = (net.n_inputs(), net.n_outputs());
            for _ in 0..64 {
                net.step(&[1.0; 16][..ni], &mut y[..no]).unwrap();
                assert!(y[..no].iter().all(|v| v.is_finite()));
            }
        }
    }
}

/// The reference network in format version 1 (no typed metadata): the
/// same parameters as the current reference model.
const V1_REFERENCE: &[u8] = include_bytes!("fixtures/v1_reference.rvnt");
/// The demo's state-space model in format version 1 (no typed metadata).
const V1_STATE_SPACE: &[u8] = include_bytes!("fixtures/v1_state_space.rvnt");

#[test]
fn version_1_files_still_load_with_their_names() {
    let old = load::<2, 16, 160, 1>(V1_REFERENCE).unwrap();
    assert_eq!(old.meta.version, 1);
    assert!(old.meta.inputs_are(&["tau_x", "tau_z", "tau_n"]));
    assert!(old.meta.outputs_are(&["u", "v", "w", "p", "q", "r"]));
    assert!(old
        .meta
        .inputs
        .iter()
        .all(|c| c.unit.is_empty() && c.range.is_none()));
    assert_eq!(old.meta.notes, "{\"note\":\"test fixture\"}");
    let (p, _) = reference_bytes();
    let mut flat = vec![0.0f32; p.len()];
    old.network.to_flat(&mut flat).unwrap();
    assert!(flat
        .iter()
        .zip(&p)
        .all(|(a, b)| a.to_bits() == (*b as f32).to_bits()));
    let ss = load_state_space::<9, 4, 32, 32>(V1_STATE_SPACE).unwrap();
    assert_eq!(ss.meta.version, 1);
    assert!(ss.meta.states.is_empty());
    assert!(ss.meta.notes.contains("\"states\""));
}

fn typed_info() -> ModelInfo {
    let ch = |name: &str, unit: &str, lo: f32, hi: f32| ChannelInfo {
        name: name.into(),
        unit: unit.into(),
        range: Some([lo, hi]),
    };
    ModelInfo {
        sample_time: 0.2,
        inputs: vec![
            ch("tau_x", "1", -1.0, 1.0),
            ch("tau_z", "1", -0.5, 0.75),
            ch("tau_n", "N·m", -3.0, 3.0),
        ],
        outputs: ["u", "v", "w", "p", "q", "r"]
            .iter()
            .map(|n| {
                ch(
                    n,
                    if "uvw".contains(n) { "m/s" } else { "rad/s" },
                    -0.5,
                    1.5,
                )
            })
            .collect(),
        states: vec![],
        current: CurrentUse::Relative,
        notes: "{}".into(),
    }
}

#[test]
fn typed_metadata_round_trips_and_is_checked() {
    let (p, _) = reference_bytes();
    let shapes = reference_shape();
    let bytes = to_bytes(3, &shapes, &p, &typed_info()).unwrap();
    let m = load::<2, 16, 160, 1>(&bytes).unwrap();
    assert_eq!(m.meta.sample_time, 0.2);
    assert_eq!(m.meta.current, CurrentUse::Relative);
    let units: Vec<&str> = m.meta.inputs.iter().map(|c| c.unit).collect();
    assert_eq!(units, ["1", "1", "N·m"]);
    assert_eq!(m.meta.inputs.get(1).unwrap().range, Some([-0.5, 0.75]));
    assert_eq!(m.meta.outputs.get(3).unwrap().unit, "rad/s");
    // A range with min > max, or NaN, is refused.
    let mut i = typed_info();
    i.outputs[2].range = Some([1.0, -1.0]);
    assert_eq!(
        load::<2, 16, 160, 1>(&to_bytes(3, &shapes, &p, &i).unwrap())
            .map(|_| ())
            .unwrap_err(),
        LoadError::BadRange
    );
    i.outputs[2].range = Some([f32::NAN, 1.0]);
    assert_eq!(
        load::<2, 16, 160, 1>(&to_bytes(3, &shapes, &p, &i).unwrap())
            .map(|_| ())
            .unwrap_err(),
        LoadError::BadRange
    );
    // More channels than a file may name is an encoding error, not a
    // file the controller cannot read.
    let mut i = typed_info();
    i.inputs = (0..256)
        .map(|k| ChannelInfo::named(&format!("x{k}")))
        .collect();
    assert_eq!(
        to_bytes(3, &shapes, &p, &i),
        Err(EncodeError::TooManyChannels {
            field: "inputs",
            got: 256
        })
    );
    // A network file naming states is malformed for its kind.
    let mut i = typed_info();
    i.states = vec!["u".into()];
    assert_eq!(
        load::<2, 16, 160, 1>(&to_bytes(3, &shapes, &p, &i).unwrap())
            .map(|_| ())
            .unwrap_err(),
        LoadError::NameCount
    );
}

#[test]
fn one_loader_for_either_kind() {
    let (_, net_bytes) = reference_bytes();
    let any = McuModel::load(&net_bytes).unwrap();
    assert_eq!(any.kind_name(), "network");
    assert_eq!(any.param_count(), reference_bytes().0.len());
    let any = HostModel::load(V1_STATE_SPACE).unwrap();
    assert_eq!(any.kind_name(), "statespace");
    assert_eq!(any.meta().outputs.len(), 6);
    let shape = StateSpaceShape {
        nx: 1,
        nu: 1,
        h: 1,
        h2: 0,
        n_out: 1,
        activation: Activation::Tanh,
        linear: false,
    };
    let ss = state_space_to_bytes(
        shape,
        &vec![0.5; shape.param_count()],
        &ModelInfo {
            states: vec!["u".into()],
            ..ModelInfo::named(0.1, &["tau_x"], &["u"])
        },
    )
    .unwrap();
    assert_eq!(McuModel::load(&ss).unwrap().kind_name(), "statespace");
    let mut bad = ss.clone();
    bad[0] = b'X';
    assert_eq!(
        McuModel::load(&bad).map(|_| ()).unwrap_err(),
        LoadError::BadMagic
    );
}

#[test]
fn state_space_activation_is_recorded_and_checked() {
    let shape = StateSpaceShape {
        nx: 2,
        nu: 1,
        h: 3,
        h2: 0,
        n_out: 1,
        activation: Activation::FastTanh,
        linear: false,
    };
    let info = ModelInfo {
        states: vec!["u".into(), "v".into()],
        ..ModelInfo::named(0.1, &["tau_x"], &["u"])
    };
    let p: Vec<f64> = (0..shape.param_count())
        .map(|i| if i < 8 { 1.0 } else { 1.5 * (i as f64).sin() })
        .collect();
    let fast = state_space_to_bytes(shape, &p, &info).unwrap();
    let m = dynnet::load_state_space::<9, 4, 32, 32>(&fast)
        .unwrap()
        .model;
    assert_eq!(m.shape(), shape);
    // The same parameters with tanh: a tanh file has no activation byte
    // (older readers load it), and the two models step differently.
    let tanh_shape = StateSpaceShape {
        activation: Activation::Tanh,
        ..shape
    };
    let slow = state_space_to_bytes(tanh_shape, &p, &info).unwrap();
    assert_eq!(fast.len(), slow.len() + 2);
    let mut t = dynnet::load_state_space::<9, 4, 32, 32>(&slow)
        .unwrap()
        .model;
    assert_eq!(t.shape(), tanh_shape);
    let mut f = m.clone();
    let (mut yf, mut yt) = ([0.0f32], [0.0f32]);
    for _ in 0..3 {
        f.step(&[2.0], &mut yf).unwrap();
        t.step(&[2.0], &mut yt).unwrap();
    }
    assert_ne!(f.state(), t.state());
    assert!((f.state()[0] - t.state()[0]).abs() < 1e-2);
    // Logistic is not a state-space activation: refused at load and build.
    let err = StateSpace::<f32, 9, 4, 32, 32>::from_flat(
        StateSpaceShape {
            activation: Activation::Logistic,
            ..shape
        },
        0.1,
        &p.iter().map(|v| *v as f32).collect::<Vec<_>>(),
    )
    .unwrap_err();
    assert_eq!(err, NetError::Activation);
}
