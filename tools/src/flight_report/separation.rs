//! The minimum distance between airframes against time, and each airframe's nearest approach.
//!
//! The positions of every airframe are interpolated linearly onto the first airframe's outer-rate
//! times, within the span all logs cover (in lock-step the grids are the same and nothing is
//! interpolated; in real time a dropout or a skipped sample leaves a gap that interpolation bridges).

use super::flight::Flight;

/// Position of `f` at `t`, linearly interpolated (`None` outside its samples).
fn at(f: &Flight, t: f64) -> Option<[f64; 3]> {
    let ts = &f.t_outer_s;
    let k = ts.partition_point(|x| *x < t);
    if k < ts.len() && ts[k] == t {
        return Some(f.p_ned_m[k]);
    }
    if k == 0 || k >= ts.len() {
        return None;
    }
    let (t0, t1) = (ts[k - 1], ts[k]);
    let w = (t - t0) / (t1 - t0);
    let (a, b) = (f.p_ned_m[k - 1], f.p_ned_m[k]);
    Some(std::array::from_fn(|c| a[c] + w * (b[c] - a[c])))
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The separations of a formation.
#[derive(Debug, Clone, PartialEq)]
pub struct Separation {
    /// `(t, min over pairs)` (s, m).
    pub min_over_time: Vec<(f64, f64)>,
    /// Per airframe (in `flights` order), the nearest approach of any other (m).
    pub nearest_m: Vec<f64>,
}

/// Separations of `flights`; `None` for fewer than two airframes.
pub fn separation(flights: &[Flight]) -> Option<Separation> {
    if flights.len() < 2 {
        return None;
    }
    let n = flights.len();
    let mut nearest_m = vec![f64::INFINITY; n];
    let mut min_over_time = Vec::with_capacity(flights[0].t_outer_s.len());
    let mut p = vec![[0.0; 3]; n];
    'time: for &t in &flights[0].t_outer_s {
        for (i, f) in flights.iter().enumerate() {
            match at(f, t) {
                Some(x) => p[i] = x,
                None => continue 'time,
            }
        }
        let mut m = f64::INFINITY;
        for i in 0..n {
            for j in i + 1..n {
                let d = dist(&p[i], &p[j]);
                m = m.min(d);
                nearest_m[i] = nearest_m[i].min(d);
                nearest_m[j] = nearest_m[j].min(d);
            }
        }
        min_over_time.push((t, m));
    }
    Some(Separation {
        min_over_time,
        nearest_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::ulog::LogEnd;

    fn f(i: usize, t: Vec<f64>, p: Vec<[f64; 3]>) -> Flight {
        Flight {
            airframe: i,
            path: format!("ap{i}.ulg").into(),
            scenario: String::new(),
            ver_sw: String::new(),
            gains_preset: String::new(),
            e_p_m: vec![[0.0; 3]; t.len()],
            e_p_norm_m: vec![0.0; t.len()],
            ref_ned_m: p.clone(),
            p_ned_m: p,
            t_inner_s: t.clone(),
            t_outer_s: t,
            att_err_rad: vec![],
            demand_rad: vec![],
            command_rad: vec![],
            limits_rad: [1.0; 4],
            dropouts: 0,
            dropout_ms: 0,
            end: LogEnd::Closed,
            bytes: 0,
        }
    }

    #[test]
    fn nearest_approach_on_a_shared_and_an_interpolated_grid() {
        // a at the origin; b passes along x at y = 3 (closest 3 m at t = 1); c far away, sampled at
        // half the rate (interpolated).
        let t: Vec<f64> = (0..5).map(|k| k as f64 * 0.5).collect();
        let a = f(0, t.clone(), vec![[0.0; 3]; 5]);
        let b = f(1, t.clone(), t.iter().map(|t| [4.0 * (t - 1.0), 3.0, 0.0]).collect());
        let c = f(
            2,
            vec![0.0, 1.0, 2.0],
            vec![[0.0, 0.0, 10.0], [0.0, 0.0, 12.0], [0.0, 0.0, 14.0]],
        );
        let s = separation(&[a, b, c]).unwrap();
        assert_eq!(s.min_over_time.len(), 5);
        assert_eq!(s.min_over_time[2], (1.0, 3.0));
        assert_eq!(s.min_over_time[0], (0.0, 5.0));
        assert_eq!(s.nearest_m, [3.0, 3.0, 10.0]);
        assert!(separation(&[f(0, vec![0.0], vec![[0.0; 3]])]).is_none());
    }
}
