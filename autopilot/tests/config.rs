//! Configuration files: presets load, bad values are named.

use autopilot::{AutopilotConfig, Gains, Law};
use std::path::Path;

#[test]
fn shipped_gain_files_match_the_presets() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("gains");
    for (name, preset) in [
        ("paper", Gains::paper()),
        ("tuned", Gains::tuned()),
        ("extended", Gains::extended()),
    ] {
        let text = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        let cfg = AutopilotConfig::from_toml(&text, Path::new(name)).unwrap();
        assert_eq!(cfg.gains, preset, "{name}.toml");
    }
}

#[test]
fn errors_name_file_field_and_value() {
    let p = Path::new("ap.toml");
    let e = AutopilotConfig::from_toml("[rates]\ninner_hz = 1000\nouter_hz = 300\n", p)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ap.toml") && e.contains("rates.outer_hz") && e.contains("300"),
        "{e}"
    );
    let e = AutopilotConfig::from_toml("law = \"fancy\"\n", p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("fancy"), "{e}");
    let e = AutopilotConfig::from_toml("[gains.outer]\nk1v = -1\nk2v = 0\nk3v = 1\nk4v = 1\n[gains.inner]\nbeta2 = 1\nk1 = 0\nk2 = 1\nk3 = 0\nk4 = 1\n", p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("gains.outer.k1v") && e.contains("-1"), "{e}");
    let e = AutopilotConfig::from_toml("sig_eps = nan\n", p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("sig_eps"), "{e}");
    let ok = AutopilotConfig::from_toml("law = \"paper\"\n", p).unwrap();
    assert_eq!(ok.law, Law::Paper);
    assert_eq!(ok.gains, Gains::tuned());
    assert_eq!(AutopilotConfig::from_toml("", p).unwrap().gains, Gains::extended());
}

#[test]
fn a_file_takes_the_defaults_of_its_law() {
    let p = Path::new("ap.toml");
    let paper = AutopilotConfig::from_toml("law = \"paper\"\n[rates]\ninner_hz = 500\nouter_hz = 100\n", p).unwrap();
    let expected = AutopilotConfig {
        rates: autopilot::Rates {
            inner_hz: 500,
            outer_hz: 100,
        },
        ..AutopilotConfig::for_law(Law::Paper)
    };
    assert_eq!(paper, expected);
    let ext = AutopilotConfig::from_toml("[filters]\ninner_tau_periods = 7\n", p).unwrap();
    assert_eq!(ext.filters.inner_tau_periods, 7.0);
    assert_eq!(
        ext.filters.outer_tau_periods,
        AutopilotConfig::default().filters.outer_tau_periods
    );
    assert_eq!(ext.law, Law::Extended);
    let e = AutopilotConfig::from_toml("[filters]\ninner_tau = 7\n", p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("inner_tau"), "unknown fields are refused: {e}");
}
