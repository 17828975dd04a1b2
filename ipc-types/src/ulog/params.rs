//! ULog parameters ('P' messages): `int32_t` or `float` values under names of `a-zA-Z0-9_-/`.

use serde::Serialize;

/// A parameter value (the two types ULog allows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    Int32(i32),
    Float(f32),
}

impl ParamValue {
    /// The value as f64.
    pub fn as_f64(self) -> f64 {
        match self {
            Self::Int32(v) => v as f64,
            Self::Float(v) => v as f64,
        }
    }
}

/// One parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ULogParam {
    pub name: String,
    pub value: ParamValue,
}

impl ULogParam {
    pub fn int(name: &str, v: i32) -> Self {
        Self {
            name: name.into(),
            value: ParamValue::Int32(v),
        }
    }
    pub fn float(name: &str, v: f64) -> Self {
        Self {
            name: name.into(),
            value: ParamValue::Float(v as f32),
        }
    }
}

/// `MAV_TYPE` = 4: a helicopter (what Flight Review reads the vehicle type from).
pub const MAV_TYPE: &str = "MAV_TYPE";
pub const MAV_TYPE_HELICOPTER: i32 = 4;
/// The parameters the sink itself needs, as [`params_of`] names them from the autopilot's
/// configuration (`rates.inner_hz`, `rates.outer_hz`, `limits.*_rad`).
pub const INNER_HZ: &str = "RATES_INNER_HZ";
pub const OUTER_HZ: &str = "RATES_OUTER_HZ";
pub const LIMITS_RAD: [&str; 4] = ["LIMITS_COL_RAD", "LIMITS_LON_RAD", "LIMITS_LAT_RAD", "LIMITS_PED_RAD"];

/// True for a valid parameter or info name (`a-zA-Z0-9_-/`, 1-200 characters).
pub fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 200
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'/')
}

/// Why a configuration could not be turned into parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamsError {
    /// The value does not serialise to a JSON object of numbers, booleans, strings and arrays.
    NotAnObject(String),
    /// An integer outside `int32_t`.
    OutOfRange { name: String, value: String },
}

impl std::fmt::Display for ParamsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotAnObject(e) => write!(f, "parameters: {e}"),
            Self::OutOfRange { name, value } => write!(f, "parameter {name} = {value} does not fit int32_t"),
        }
    }
}

impl std::error::Error for ParamsError {}

/// The numbers of a configuration as parameters, named by their path in upper case joined by `_`
/// (`gains.outer.k1v` → `GAINS_OUTER_K1V`, an array element `outer_sig_eps[1]` → `OUTER_SIG_EPS_1`):
/// JSON integers become `int32_t`, other numbers `float` (f32: 7 significant digits), booleans
/// `int32_t` 0/1. Strings (such as the law's name) are not parameters and are left out: they belong
/// in info messages. Sorted by name.
pub fn params_of(config: &impl Serialize) -> Result<Vec<ULogParam>, ParamsError> {
    let v = serde_json::to_value(config).map_err(|e| ParamsError::NotAnObject(e.to_string()))?;
    if !v.is_object() {
        return Err(ParamsError::NotAnObject(format!("a {} is not an object", kind(&v))));
    }
    let mut out = Vec::new();
    flatten(&v, "", &mut out)?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

fn kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "boolean",
        serde_json::Value::Number(_) => "number",
        serde_json::Value::String(_) => "string",
        serde_json::Value::Array(_) => "array",
        serde_json::Value::Object(_) => "object",
    }
}

fn flatten(v: &serde_json::Value, path: &str, out: &mut Vec<ULogParam>) -> Result<(), ParamsError> {
    let join = |k: &str| {
        let k = k.to_ascii_uppercase();
        if path.is_empty() {
            k
        } else {
            format!("{path}_{k}")
        }
    };
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(x, &join(k), out)?;
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(x, &join(&i.to_string()), out)?;
            }
        }
        serde_json::Value::Number(n) => {
            let value = match (n.as_i64(), n.as_u64()) {
                (Some(i), _) => ParamValue::Int32(i32::try_from(i).map_err(|_| ParamsError::OutOfRange {
                    name: path.into(),
                    value: n.to_string(),
                })?),
                (None, Some(u)) => {
                    return Err(ParamsError::OutOfRange {
                        name: path.into(),
                        value: u.to_string(),
                    })
                }
                _ => ParamValue::Float(n.as_f64().unwrap_or(f64::NAN) as f32),
            };
            out.push(ULogParam {
                name: path.into(),
                value,
            });
        }
        serde_json::Value::Bool(b) => out.push(ULogParam::int(path, *b as i32)),
        serde_json::Value::String(_) | serde_json::Value::Null => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Inner {
        k1v: f64,
        on: bool,
    }
    #[derive(Serialize)]
    struct Cfg {
        law: &'static str,
        gains: Inner,
        inner_hz: u32,
        eps: [f64; 2],
    }

    #[test]
    fn a_config_flattens_to_typed_upper_case_names() {
        let p = params_of(&Cfg {
            law: "extended",
            gains: Inner { k1v: 0.3, on: true },
            inner_hz: 1000,
            eps: [1e-2, 1e-3],
        })
        .unwrap();
        let names: Vec<&str> = p.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(names, ["EPS_0", "EPS_1", "GAINS_K1V", "GAINS_ON", "INNER_HZ"]);
        assert_eq!(p[1].value, ParamValue::Float(1e-3));
        assert_eq!(p[3].value, ParamValue::Int32(1));
        assert_eq!(p[4].value, ParamValue::Int32(1000));
        assert!(p.iter().all(|x| valid_name(&x.name)));
        assert!(params_of(&3.0).is_err());
        assert!(matches!(
            params_of(&serde_json::json!({"big": 3_000_000_000u64})),
            Err(ParamsError::OutOfRange { .. })
        ));
        assert!(!valid_name("gains.k1v") && !valid_name(""));
    }
}
