//! `pih config`: the default configuration as a TOML document to start a configuration file from.

use pih_sim::TestBedConfig;

/// The default configuration, with a header saying its units.
pub fn run() -> String {
    format!(
        "# pih {} test-bed configuration. All values SI: m, s, N, N·m, rad, kg.\n\
         # Fields left out of a file take these defaults.\n\n{}",
        env!("CARGO_PKG_VERSION"),
        TestBedConfig::default().to_toml()
    )
}
