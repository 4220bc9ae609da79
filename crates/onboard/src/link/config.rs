//! The link's settings.

/// When the link sends its estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Emit {
    /// Send the estimate on every tick.
    Always,
    /// Only while the DVL is stale (the DVL itself feeds the autopilot
    /// otherwise).
    DuringDropout,
}

/// What closes a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Clock {
    /// The autopilot's `ATTITUDE.time_boot_ms` (see the module's docs).
    Stream,
    /// The caller's timer: `Link::inputs` once per period.
    External,
}

/// The link's settings: MAVLink ids, when to send, the tick clock, depth
/// conversion, DVL checks and staleness.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkConfig {
    /// The link's MAVLink system id (a companion component shares the
    /// autopilot's).
    pub sysid: u8,
    /// The link's component id (197: `MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY`).
    pub compid: u8,
    /// When the estimate is sent.
    pub emit: Emit,
    /// A health line every this many ticks (0: never).
    pub health_every: u16,
    /// Tick period, ms (the controller's `dt`).
    pub tick_ms: u32,
    /// What closes a tick.
    pub clock: Clock,
    /// Pressure at the surface, hPa.
    pub surface_hpa: f32,
    /// Water density, kg/m³.
    pub water_density: f32,
    /// Gravitational acceleration for the pressure-to-depth conversion, m/s².
    pub gravity: f32,
    /// A `VISION_POSITION_DELTA` below this confidence (%) has no bottom
    /// lock.
    pub dvl_min_confidence: f32,
    /// A `VISION_POSITION_DELTA` over a longer interval (µs) is not a
    /// velocity.
    pub dvl_max_interval_us: u64,
    /// A `VISION_SPEED_ESTIMATE` with a larger variance (m²/s²) has no
    /// bottom lock.
    pub dvl_max_variance: f32,
    /// The estimate's variance at a DVL fix, m²/s².
    pub fix_variance: f32,
    /// Its growth per second without a fix, m²/s² per s.
    pub variance_growth: f32,
    /// Its ceiling, m²/s².
    pub max_variance: f32,
    /// A sensor quiet for longer is reported stale, ms.
    pub stale_ms: u32,
}

impl LinkConfig {
    /// A BlueROV2 in fresh water beside ArduSub at 10 Hz.
    pub const DEFAULT: LinkConfig = LinkConfig {
        sysid: 1,
        compid: 197,
        emit: Emit::Always,
        health_every: 10,
        tick_ms: 100,
        clock: Clock::Stream,
        surface_hpa: 1013.25,
        water_density: 1000.0,
        gravity: 9.80665,
        dvl_min_confidence: 50.0,
        dvl_max_interval_us: 1_000_000,
        dvl_max_variance: 0.01,
        fix_variance: 1e-4,
        variance_growth: 2.5e-3,
        max_variance: 25.0,
        stale_ms: 1000,
    };
}
