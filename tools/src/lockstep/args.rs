//! `sim`'s options that are more than a number: loop rates and gains (messages name the option).

use autopilot::{AutopilotConfig, Gains, Rates};
use std::path::PathBuf;

/// `--rates INNER_HZ,OUTER_HZ`, or a message naming the option and the value.
pub fn parse_rates(s: &str) -> Result<Rates, String> {
    let bad = || format!("--rates `{s}`: expected INNER_HZ,OUTER_HZ, e.g. 1000,250");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let inner_hz = a.trim().parse().map_err(|_| bad())?;
    let outer_hz = b.trim().parse().map_err(|_| bad())?;
    Ok(Rates { inner_hz, outer_hz })
}

/// `--gains`: a preset name (paper, tuned, extended) or an autopilot TOML file's `[gains]`.
pub fn load_gains(s: &str) -> Result<Gains, String> {
    if let Some(g) = Gains::preset(s) {
        return Ok(g);
    }
    let path = PathBuf::from(s);
    if !path.exists() {
        return Err(format!(
            "--gains `{s}`: neither a preset (paper, tuned, extended) nor an existing file"
        ));
    }
    // A gains file is an autopilot configuration fragment with [gains.outer] and [gains.inner].
    Ok(AutopilotConfig::load(&path).map_err(|e| e.to_string())?.gains)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_gains_parse_or_name_the_option() {
        assert_eq!(
            parse_rates(" 500, 100").unwrap(),
            Rates {
                inner_hz: 500,
                outer_hz: 100
            }
        );
        assert!(parse_rates("1000").unwrap_err().starts_with("--rates `1000`"));
        assert!(parse_rates("a,b").unwrap_err().contains("INNER_HZ,OUTER_HZ"));
        assert_eq!(load_gains("paper").unwrap(), Gains::preset("paper").unwrap());
        assert!(load_gains("/no/such/gains.toml")
            .unwrap_err()
            .starts_with("--gains `/no/such/gains.toml`"));
    }
}
