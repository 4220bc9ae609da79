//! `rovnet import`: its arguments and their conversion into an
//! [`ImportConfig`].

pub use crate::commands::import::ImportConfig;
use crate::error::{flag_bail, Result};
use crate::import::rows::{Inputs, Span};
use crate::import::SourceKind;
use dynamics::thrusters::Frame;
use std::path::PathBuf;

/// Turn vehicle logs into the data CSV that train and evaluate read.
///
/// Reads ArduSub DataFlash logs (.BIN, from the flight controller), MAVLink
/// telemetry logs (.tlog, from QGroundControl or BlueOS) and ROS 2 bags
/// (MCAP, or the sqlite3 .db3 of older distributions; a bag's directory
/// works too). Writes one row per --dt seconds: tau_x..tau_n from the motor
/// PWM (the Blue Robotics T200's thrust table at the battery voltage,
/// MOT_n_DIRECTION, ArduSub's FRAME_CONFIG and the thrusters' geometry),
/// u v w from a DVL (VISO/VISV, VISION_POSITION_DELTA /
/// VISION_SPEED_ESTIMATE), motion-capture twist or differentiated
/// positions, p q r from the gyro, phi theta psi from the attitude, z from
/// the depth sensor. It prints what the log holds (duration, armed time,
/// channels and rates, gaps, corrupt frames) and what it lacks for
/// identification. Corrupt frames are counted and skipped; an error writes
/// nothing. A log may be up to 4 GiB (it is held in memory whole).
///
/// Examples:
///
///   rovnet import 00000012.BIN --out dive12.csv
///
///   rovnet import dive.tlog --vehicle my_rov.toml --battery 15.2 --out dive.csv
///
///   rovnet import rosbag2_dir --velocity twist --out tank.csv
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct ImportArgs {
    /// The logs (.BIN, .tlog, .mcap, .db3 or a ROS 2 bag directory).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Output CSV (`-`: standard output); with several logs, a directory
    /// that gets one LOG_NAME.csv per log. Written with --dump once every
    /// log is imported: an error leaves the earlier files as they were.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Sample time of the rows, s: inputs are held from their last sample,
    /// states interpolated (angles the short way round).
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub dt: f64,
    /// thrust: tau_* in N and N·m from the motor PWM. commands: the pilot's
    /// unitless commands in [-1, 1] (MANUAL_CONTROL or RCIN), recorded as
    /// stick commands by train.
    #[arg(long, value_enum, default_value = "thrust")]
    pub inputs: Inputs,
    /// A vehicle preset or TOML file whose `[thrusters]` section gives the
    /// thruster positions and directions (see vehicles/bluerov2-heavy.toml).
    /// Default: the standard BlueROV2 layout of the log's FRAME_CONFIG.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// The ArduSub frame, for a log that does not record FRAME_CONFIG:
    /// vectored (standard BlueROV2) or vectored-6dof (Heavy).
    #[arg(long, value_parser = parse_frame)]
    pub frame: Option<Frame>,
    /// Battery voltage for the T200 table, V (10–20), instead of the log's
    /// (BAT, SYS_STATUS, BatteryState) or the vehicle file's.
    #[arg(long, allow_negative_numbers = true)]
    pub battery: Option<f64>,
    /// MOT_n_DIRECTION of M1,M2,… (1 or -1 each), instead of the log's
    /// parameters (PARM, PARAM_VALUE).
    #[arg(long, value_name = "D1,D2,...", allow_hyphen_values = true)]
    pub mot_direction: Option<String>,
    /// Where u v w come from: dvl, twist (motion capture), position
    /// (differentiated measured positions), ekf (the autopilot's estimate,
    /// not a measurement). Default: the first of dvl, twist, position the
    /// log has.
    #[arg(long, value_enum)]
    pub velocity: Option<SourceKind>,
    /// armed: from the first arming to the last disarming (an error if the
    /// vehicle is never armed); all: the whole log.
    #[arg(long, value_enum, default_value = "armed")]
    pub span: Span,
    /// Also write the decoded messages, unresampled, as DIR/NAME.csv (one
    /// column per field; a .BIN's every message type, a .tlog's that rovnet
    /// uses): to check a log by eye or against another decoder.
    #[arg(long, value_name = "DIR")]
    pub dump: Option<PathBuf>,
}

fn parse_frame(s: &str) -> std::result::Result<Frame, String> {
    match s {
        "vectored" | "1" => Ok(Frame::Vectored),
        "vectored-6dof" | "2" => Ok(Frame::Vectored6Dof),
        _ => Err(format!("{s:?}: expected vectored or vectored-6dof")),
    }
}

impl ImportArgs {
    /// The import these flags ask for, checked.
    pub fn config(&self) -> Result<ImportConfig> {
        if let Some(b) = self.battery {
            if !(10.0..=20.0).contains(&b) {
                flag_bail!("--battery", "{b}: the T200 table covers 10–20 V");
            }
        }
        let mot_direction = match &self.mot_direction {
            None => None,
            Some(s) => {
                let v: std::result::Result<Vec<i8>, _> =
                    s.split(',').map(|x| x.trim().parse::<i8>()).collect();
                match v {
                    Ok(v)
                        if !v.is_empty()
                            && v.len() <= 8
                            && v.iter().all(|d| *d == 1 || *d == -1) =>
                    {
                        Some(v)
                    }
                    _ => flag_bail!(
                        "--mot-direction",
                        "{s:?}: expected up to 8 comma-separated values, each 1 or -1"
                    ),
                }
            }
        };
        Ok(ImportConfig {
            logs: self.logs.clone(),
            out: self.out.clone(),
            dt: self.dt,
            inputs: self.inputs,
            vehicle: self.vehicle.clone(),
            frame: self.frame,
            battery: self.battery,
            mot_direction,
            velocity: self.velocity,
            span: self.span,
            dump: self.dump.clone(),
        })
    }
}
