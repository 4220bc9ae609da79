//! Loading a model file: the envelope (magic, version, CRC), the
//! metadata, and the parameters checked into a model of either kind, in
//! place or by value.

use super::*;

/// A decoded message of either version, before the shape is checked.
pub(super) struct Decoded<'a> {
    pub(super) kind: u8,
    pub(super) n_inputs: u8,
    pub(super) layers: &'a [u8],
    pub(super) params: &'a [u8],
    pub(super) meta: ModelMeta<'a>,
}

/// Length, magic, version, CRC and message structure: the checks every
/// kind of model shares.
pub(super) fn decode(bytes: &[u8]) -> Result<Decoded<'_>, LoadError> {
    if bytes.len() < 4 + 1 + 4 {
        return Err(if bytes.len() >= 4 && bytes[..4] != MAGIC {
            LoadError::BadMagic
        } else {
            LoadError::Truncated
        });
    }
    if bytes[..4] != MAGIC {
        return Err(LoadError::BadMagic);
    }
    let (version, _) =
        postcard::take_from_bytes::<u16>(&bytes[4..]).map_err(|_| LoadError::Truncated)?;
    if version == 0 || version > VERSION {
        return Err(LoadError::UnsupportedVersion { found: version });
    }
    // Check the CRC over the whole message first, so that any corruption is
    // reported as such (postcard checks it again while decoding).
    let n = bytes.len() - 4;
    let stored = u32::from_le_bytes([bytes[n], bytes[n + 1], bytes[n + 2], bytes[n + 3]]);
    if CRC.checksum(&bytes[..n]) != stored {
        return Err(LoadError::BadCrc);
    }
    // The CRC of the whole message has passed: whatever fails now is the
    // structure (postcard would report a short parse as a CRC error).
    let map = |_| LoadError::Malformed;
    let d = if version == 1 {
        let w: WireV1<'_> = postcard::from_bytes_crc32(bytes, CRC.digest()).map_err(map)?;
        let inputs = Channels::from_names(w.input_names);
        let current = if inputs.iter().any(|c| c.name == "current_bx") {
            CurrentUse::Input
        } else {
            CurrentUse::Ignored
        };
        Decoded {
            kind: w.kind,
            n_inputs: w.n_inputs,
            layers: w.layers,
            params: w.params,
            meta: ModelMeta {
                version,
                sample_time: w.sample_time,
                inputs,
                outputs: Channels::from_names(w.output_names),
                states: Names::empty(),
                current,
                notes: w.metadata,
            },
        }
    } else {
        let w: Wire<'_> = postcard::from_bytes_crc32(bytes, CRC.digest()).map_err(map)?;
        let current = CurrentUse::from_code(w.current)
            .ok_or(LoadError::UnknownCurrent { code: w.current })?;
        Decoded {
            kind: w.kind,
            n_inputs: w.n_inputs,
            layers: w.layers,
            params: w.params,
            meta: ModelMeta {
                version,
                sample_time: w.sample_time,
                inputs: Channels::from_wire(w.inputs)?,
                outputs: Channels::from_wire(w.outputs)?,
                states: Names::from_wire(w.states)?,
                current,
                notes: w.notes,
            },
        }
    };
    if !(d.meta.sample_time > 0.0 && d.meta.sample_time <= MAX_SAMPLE_TIME) {
        return Err(LoadError::BadSampleTime);
    }
    let bad_range = |c: Channel<'_>| {
        c.range
            .is_some_and(|[lo, hi]| !(lo <= hi) || !lo.is_finite() || !hi.is_finite())
    };
    if d.meta
        .inputs
        .iter()
        .chain(d.meta.outputs.iter())
        .any(bad_range)
    {
        return Err(LoadError::BadRange);
    }
    Ok(d)
}

/// The kind check's error: a kind this build knows, or one it does not.
pub(crate) fn wrong_kind(found: u8, expected: u8) -> LoadError {
    if found <= KIND_HYBRID {
        LoadError::WrongKind { found, expected }
    } else {
        LoadError::UnknownKind { kind: found }
    }
}

/// The kind code of a model file that passes the common checks (magic,
/// version, CRC, structure), for callers that dispatch on it.
pub fn kind_of(bytes: &[u8]) -> Result<u8, LoadError> {
    decode(bytes).map(|d| d.kind)
}

/// Validates and loads a state-space model file (kind 1): `layers` holds
/// `[nx, nu, h, n_out]` (one hidden layer, tanh), `[nx, nu, h, n_out, h2]`
/// (two, tanh), `[nx, nu, h, n_out, h2, activation]` (`h2` may be 0) or,
/// from version 3, `[nx, nu, h, n_out, h2, activation, 1]` (with the
/// linear part), `params` the layout of [`StateSpace::from_flat`].
pub fn load_state_space<const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    bytes: &[u8],
) -> Result<StateSpaceModel<'_, NX, NU, H, H2>, LoadError> {
    let mut model = StateSpace::placeholder();
    let meta = load_state_space_into(bytes, &mut model)?;
    Ok(StateSpaceModel { model, meta })
}

/// [`load_state_space`] into existing storage, in place (no second copy
/// on the stack, for an MCU). On error `model` is unchanged.
pub fn load_state_space_into<
    'a,
    const NX: usize,
    const NU: usize,
    const H: usize,
    const H2: usize,
>(
    bytes: &'a [u8],
    model: &mut StateSpace<f32, NX, NU, H, H2>,
) -> Result<ModelMeta<'a>, LoadError> {
    let d = decode(bytes)?;
    if d.kind != KIND_STATE_SPACE {
        return Err(wrong_kind(d.kind, KIND_STATE_SPACE));
    }
    let shape = state_space_shape(d.layers, d.meta.version)?;
    if d.n_inputs as usize != shape.nu
        || d.meta.inputs.len() != shape.nu
        || d.meta.outputs.len() != shape.n_out
        || (d.meta.version >= 2 && d.meta.states.len() != shape.nx)
    {
        return Err(LoadError::NameCount);
    }
    assign_state_space(shape, d.meta.sample_time, d.params, model)?;
    Ok(d.meta)
}

/// A state-space model's shape from its `layers` bytes (kind 1's
/// `nx, nu, h, n_out[, h2[, activation[, 1]]]`).
pub(super) fn state_space_shape(layers: &[u8], version: u16) -> Result<StateSpaceShape, LoadError> {
    let (nx, nu, h, n_out) = match layers {
        [a, b, c, e, ..] => (*a as usize, *b as usize, *c as usize, *e as usize),
        _ => return Err(LoadError::Malformed),
    };
    let (h2, code, linear) = match layers[4..] {
        [] => (0, None, false),
        [g] if g > 0 => (g as usize, None, false),
        [g, code] => (g as usize, Some(code), false),
        [g, code, 1] if version >= 3 => (g as usize, Some(code), true),
        _ => return Err(LoadError::Malformed),
    };
    let activation = match code.map(Activation::from_code) {
        None => Activation::Tanh,
        Some(Some(a @ (Activation::Tanh | Activation::FastTanh))) => a,
        Some(_) => return Err(LoadError::UnknownActivation { layer: 0 }),
    };
    Ok(StateSpaceShape {
        nx,
        nu,
        h,
        h2,
        n_out,
        activation,
        linear,
    })
}

/// A state-space model of `shape` from exactly its parameter bytes,
/// checked and written into `model` in place (unchanged on error).
pub(super) fn assign_state_space<
    const NX: usize,
    const NU: usize,
    const H: usize,
    const H2: usize,
>(
    shape: StateSpaceShape,
    dt: f32,
    params: &[u8],
    model: &mut StateSpace<f32, NX, NU, H, H2>,
) -> Result<(), LoadError> {
    let count = shape.param_count();
    if params.len() != 4 * count {
        return Err(LoadError::ParamBytes);
    }
    let values = params
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    model.assign_from_flat_iter(shape, dt, values, count)?;
    Ok(())
}

/// Validates and loads a physics model file (kind 2): `layers` holds
/// `[n_inputs, substeps]`, the states are `u v w p q r phi theta`, the
/// outputs `u v w p q r`, `params` the [`Layout`](crate::physics::Layout)
/// of the inputs.
pub fn load_physics(bytes: &[u8]) -> Result<PhysicsModel<'_>, LoadError> {
    let d = decode(bytes)?;
    if d.kind != KIND_PHYSICS {
        return Err(wrong_kind(d.kind, KIND_PHYSICS));
    }
    let (n_in, substeps) = match d.layers {
        [a, b] => (*a as usize, *b as usize),
        _ => return Err(LoadError::Malformed),
    };
    if d.n_inputs as usize != n_in || d.meta.inputs.len() != n_in {
        return Err(LoadError::NameCount);
    }
    let names = crate::physics::PHYS_STATE_NAMES;
    let named = d.meta.outputs.names_are(&names[..6])
        && d.meta.states.len() == names.len()
        && d.meta.states.iter().eq(names);
    if !named {
        return Err(crate::physics::PhysError::States.into());
    }
    let model = physics_of(n_in, substeps, d.meta.sample_time, d.params)?;
    Ok(PhysicsModel {
        model,
        meta: d.meta,
    })
}

/// A physics model of `n_in` inputs from exactly its coefficient bytes.
pub(super) fn physics_of(
    n_in: usize,
    substeps: usize,
    dt: f32,
    params: &[u8],
) -> Result<crate::physics::Physics<f32>, LoadError> {
    if n_in == 0 || n_in > crate::physics::PHYS_MAX_INPUTS {
        return Err(crate::physics::PhysError::InputCount.into());
    }
    let count = crate::physics::Layout::of(n_in).count();
    if params.len() != 4 * count {
        return Err(LoadError::ParamBytes);
    }
    let values = params
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    Ok(crate::physics::Physics::from_flat_iter(
        n_in, substeps, dt, values, count,
    )?)
}

/// Validates and loads a model file into a network of capacity
/// `(L, N, W, S)`.
pub fn load<const L: usize, const N: usize, const W: usize, const S: usize>(
    bytes: &[u8],
) -> Result<Model<'_, L, N, W, S>, LoadError> {
    let mut network = Network::placeholder();
    let meta = load_into(bytes, &mut network)?;
    Ok(Model { network, meta })
}

/// [`load`] into existing storage, in place: the way to load on an MCU
/// without a second copy of the network on the stack. On error `network`
/// is unchanged.
pub fn load_into<'a, const L: usize, const N: usize, const W: usize, const S: usize>(
    bytes: &'a [u8],
    network: &mut Network<f32, L, N, W, S>,
) -> Result<ModelMeta<'a>, LoadError> {
    let d = decode(bytes)?;
    if d.kind != KIND_DYNAMIC {
        return Err(wrong_kind(d.kind, KIND_DYNAMIC));
    }
    if !d.layers.len().is_multiple_of(3) || d.layers.is_empty() || d.layers.len() / 3 > L {
        return Err(LoadError::Network(NetError::LayerCount {
            got: d.layers.len() / 3,
            capacity: L,
        }));
    }
    let n_layers = d.layers.len() / 3;
    let mut shapes = [LayerShape {
        width: 0,
        order: 0,
        activation: Activation::Linear,
    }; L];
    for l in 0..n_layers {
        let c = &d.layers[3 * l..3 * l + 3];
        shapes[l] = LayerShape {
            width: c[0],
            order: c[1],
            activation: Activation::from_code(c[2])
                .ok_or(LoadError::UnknownActivation { layer: l })?,
        };
    }
    let shapes = &shapes[..n_layers];
    let n_inputs = d.n_inputs as usize;
    Network::<f32, L, N, W, S>::check_shape(n_inputs, shapes)?;
    if d.meta.inputs.len() != n_inputs
        || d.meta.outputs.len() != shapes[n_layers - 1].width as usize
        || !d.meta.states.is_empty()
    {
        return Err(LoadError::NameCount);
    }
    let count = param_count(n_inputs, shapes);
    if d.params.len() != 4 * count {
        return Err(LoadError::ParamBytes);
    }
    network.assign_from_flat_bytes(n_inputs, shapes, d.params)?;
    Ok(d.meta)
}

impl<const L: usize, const N: usize, const W: usize, const S: usize> Network<f32, L, N, W, S> {
    /// [`Network::from_flat`] from `f32` little-endian bytes, decoding in
    /// place (no second copy of the parameters).
    pub fn from_flat_bytes(
        n_inputs: usize,
        shapes: &[LayerShape],
        bytes: &[u8],
    ) -> Result<Self, NetError> {
        let mut net = Self::placeholder();
        net.assign_from_flat_bytes(n_inputs, shapes, bytes)?;
        Ok(net)
    }

    /// [`Network::assign_from_flat_iter`] from `f32` little-endian bytes.
    pub fn assign_from_flat_bytes(
        &mut self,
        n_inputs: usize,
        shapes: &[LayerShape],
        bytes: &[u8],
    ) -> Result<(), NetError> {
        Self::check_shape(n_inputs, shapes)?;
        let expected = param_count(n_inputs, shapes);
        if bytes.len() != 4 * expected {
            return Err(NetError::ParamCount {
                expected,
                got: bytes.len() / 4,
            });
        }
        let values = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        self.assign_from_flat_iter(n_inputs, shapes, values, expected)
    }
}
