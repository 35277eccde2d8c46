//! Error codes and axis states of the SDH2 (docs/sdh_protocol.md §1). ASCII `E<n>` replies and the
//! binary status byte share the codes.

/// A controller error code (0–36).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ErrorCode(pub u8);

impl ErrorCode {
    /// Success.
    pub const SUCCESS: ErrorCode = ErrorCode(0);
    /// Timeout.
    pub const TIMEOUT: ErrorCode = ErrorCode(6);
    /// Not enough parameters.
    pub const NOT_ENOUGH_PARAMETERS: ErrorCode = ErrorCode(11);
    /// Unknown command.
    pub const UNKNOWN_COMMAND: ErrorCode = ErrorCode(13);
    /// Command format error.
    pub const COMMAND_FORMAT: ErrorCode = ErrorCode(14);
    /// Invalid parameter.
    pub const INVALID_PARAMETER: ErrorCode = ErrorCode(23);
    /// Range error.
    pub const RANGE: ErrorCode = ErrorCode(24);
    /// Index out of bounds.
    pub const INDEX_OUT_OF_BOUNDS: ErrorCode = ErrorCode(26);
    /// Homing error.
    pub const HOMING: ErrorCode = ErrorCode(27);
    /// Axis disabled.
    pub const AXIS_DISABLED: ErrorCode = ErrorCode(28);
    /// Over temperature.
    pub const OVER_TEMPERATURE: ErrorCode = ErrorCode(29);
    /// CRC error.
    pub const CRC: ErrorCode = ErrorCode(33);
    /// Unknown error.
    pub const UNKNOWN: ErrorCode = ErrorCode(36);
    /// Number of defined codes (0–36).
    pub const COUNT: u8 = 37;

    /// A name for messages.
    pub fn name(self) -> &'static str {
        match self.0 {
            0 => "success",
            6 => "timeout",
            11 => "not enough parameters",
            13 => "unknown command",
            14 => "command format error",
            23 => "invalid parameter",
            24 => "range error",
            26 => "index out of bounds",
            27 => "homing error",
            28 => "axis disabled",
            29 => "over temperature",
            33 => "CRC error",
            36 => "unknown error",
            n if n < Self::COUNT => "controller error",
            _ => "invalid error code",
        }
    }
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "E{} ({})", self.0, self.name())
    }
}

/// The state of one axis (`state` command).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisState {
    /// 0: idle.
    Idle,
    /// 1: positioning.
    Positioning,
    /// 2: speed mode.
    SpeedMode,
    /// 3: not initialised.
    NotInitialised,
    /// 4: blocked turning clockwise.
    CwBlocked,
    /// 5: blocked turning counter-clockwise.
    CcwBlocked,
    /// 6: disabled.
    Disabled,
    /// 7: limits reached.
    LimitsReached,
}

impl AxisState {
    /// From the wire value.
    pub fn from_code(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Idle,
            1 => Self::Positioning,
            2 => Self::SpeedMode,
            3 => Self::NotInitialised,
            4 => Self::CwBlocked,
            5 => Self::CcwBlocked,
            6 => Self::Disabled,
            7 => Self::LimitsReached,
            _ => return None,
        })
    }

    /// The wire value.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// A blocked axis cannot follow its command.
    pub fn is_blocked(self) -> bool {
        matches!(self, Self::CwBlocked | Self::CcwBlocked)
    }
}
