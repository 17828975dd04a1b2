//! `sim`'s readable summary of a lock-step flight (the JSON one is [`super::report_json`]).

use super::SimReport;
use std::fmt::Write;

/// Appends one formatted line to a `String` (writing to a `String` cannot fail).
macro_rules! put {
    ($out:expr, $($arg:tt)*) => {
        let _ = writeln!($out, $($arg)*);
    };
}

/// The summary as `sim` prints it without `--json`: one figure per line, then one line per airframe
/// when there are several.
pub fn report_text(r: &SimReport) -> String {
    let mut out = String::new();
    put!(out, "airframes            {}", r.airframes_n);
    put!(out, "diverged             {}", r.diverged);
    if let Some(t) = r.interrupted_at_s {
        put!(out, "interrupted at       {t:.3} s (figures up to there)");
    }
    put!(
        out,
        "max_pos_err_m        {:.3e}   (whole flight, at {:.2} s)",
        r.max_pos_err_m,
        r.max_pos_err_t_s
    );
    put!(out, "rms_pos_err_m        {:.3e}", r.rms_pos_err_m);
    put!(out, "final_pos_err_m      {:.3e}", r.final_pos_err_m);
    put!(out, "settle_time_s        {:.3}", r.settle_time_s);
    put!(
        out,
        "max_att_err_rad      phi {:.4}  theta {:.4}  psi {:.4}",
        r.max_att_err_rad[0],
        r.max_att_err_rad[1],
        r.max_att_err_rad[2]
    );
    put!(out, "max_tilt_deg         {:.2}", r.max_tilt_deg);
    put!(
        out,
        "peak_cmd (limit)     col {:.4} ({})  lon {:.4} ({})  lat {:.4} ({})  ped {:.4} ({})",
        r.peak_cmd[0],
        r.cmd_limits[0],
        r.peak_cmd[1],
        r.cmd_limits[1],
        r.peak_cmd[2],
        r.cmd_limits[2],
        r.peak_cmd[3],
        r.cmd_limits[3]
    );
    let rv = &r.cmd_reversals_1pct_per_s;
    put!(
        out,
        "reversals > 1 %/s    col {:.1}  lon {:.1}  lat {:.1}  ped {:.1}",
        rv[0],
        rv[1],
        rv[2],
        rv[3]
    );
    if let Some(w) = &r.after_transient {
        put!(
        out,
            "after transient      t >= {} s: max_pos_err_m {:.3e} (at {:.2} s), rms {:.3e}, att phi {:.4} theta {:.4} psi {:.4}",
            r.transient_s,
            w.tracking.max_pos_err_m,
            w.tracking.max_pos_err_t_s,
            w.tracking.rms_pos_err_m,
            w.tracking.max_att_err_rad[0],
            w.tracking.max_att_err_rad[1],
            w.tracking.max_att_err_rad[2]
        );
    }
    if let Some(s) = r.min_separation_m {
        put!(out, "min_separation_m     {s:.3}");
    }
    if r.airframes_n > 1 {
        for a in &r.airframes {
            put!(
                out,
                "airframe {:>3}         max {:.3e} m at {:.2} s, rms {:.3e} m, final {:.1e} m",
                a.airframe,
                a.max_pos_err_m,
                a.max_pos_err_t_s,
                a.rms_pos_err_m,
                a.final_pos_err_m
            );
        }
    }
    out
}
