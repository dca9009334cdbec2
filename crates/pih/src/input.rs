//! Checks of user input that clap does not do: the misalignment pair and the configuration file.

use std::path::Path;

use pih_sim::TestBedConfig;

use crate::error::CliError;

/// Largest misalignment component accepted, mm: well beyond the paper's ±3 mm, and small enough
/// that the peg still starts above the fixture plate.
pub const MAX_MISALIGNMENT_MM: f64 = 50.0;

const MISALIGNMENT_ALLOWED: &str =
    "two numbers in mm separated by a comma, each within ±50, e.g. 1.5,-0.5";

/// A start misalignment as typed, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MisalignmentMm {
    /// ex, mm.
    pub x: f64,
    /// ey, mm.
    pub y: f64,
}

impl MisalignmentMm {
    /// Parses `X,Y` (mm); both finite and within ±[`MAX_MISALIGNMENT_MM`].
    pub fn parse(text: &str) -> Result<Self, CliError> {
        let bad = || CliError::Usage {
            flag: "--misalignment-mm",
            value: text.to_string(),
            allowed: MISALIGNMENT_ALLOWED,
        };
        let mut parts = text.split(',');
        let (Some(x), Some(y), None) = (parts.next(), parts.next(), parts.next()) else {
            return Err(bad());
        };
        let component = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && v.abs() <= MAX_MISALIGNMENT_MM)
        };
        match (component(x), component(y)) {
            (Some(x), Some(y)) => Ok(Self { x, y }),
            _ => Err(bad()),
        }
    }

    /// The same in metres, as the simulation takes it.
    pub fn metres(self) -> (f64, f64) {
        (self.x * 1e-3, self.y * 1e-3)
    }
}

/// The configuration from `path` (validated), or the default one.
pub fn load_config(path: Option<&Path>) -> Result<TestBedConfig, CliError> {
    let Some(path) = path else {
        return Ok(TestBedConfig::default());
    };
    let text = std::fs::read_to_string(path).map_err(|source| CliError::ConfigRead {
        path: path.to_path_buf(),
        source,
    })?;
    TestBedConfig::from_toml(&text).map_err(|source| CliError::ConfigInvalid {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_pairs() {
        let m = MisalignmentMm::parse("1.5,-0.5").unwrap();
        assert_eq!((m.x, m.y), (1.5, -0.5));
        let m = MisalignmentMm::parse(" 2 , 1 ").unwrap();
        assert_eq!((m.x, m.y), (2.0, 1.0));
        assert!(MisalignmentMm::parse("50,-50").is_ok());
    }

    #[test]
    fn rejects_everything_else() {
        for bad in [
            "", "abc", "1", "1,", ",1", "1,2,3", "100,0", "0,-50.1", "nan,0", "inf,0", "1;2",
        ] {
            let e = MisalignmentMm::parse(bad).unwrap_err();
            assert_eq!(e.exit_code(), 2);
            let msg = e.to_string();
            assert!(msg.starts_with("--misalignment-mm = \""), "{msg}");
            assert!(msg.contains("±50"), "{msg}");
        }
    }
}
