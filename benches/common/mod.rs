//! What every bench binary shares: the run settings and medians.

/// `EPSBAKE_BENCH_QUICK=1`: one short run (CI smoke run); else `EPSBAKE_BENCH_RUNS` runs
/// (default `default_runs`). `--json` prints JSON lines.
pub struct Settings {
    pub quick: bool,
    pub runs: usize,
    pub json: bool,
}

impl Settings {
    pub fn from_env(default_runs: usize) -> Settings {
        let quick = std::env::var("EPSBAKE_BENCH_QUICK").is_ok_and(|v| v == "1");
        let runs = if quick {
            1
        } else {
            std::env::var("EPSBAKE_BENCH_RUNS")
                .ok()
                .and_then(|v| v.parse().ok())
                .filter(|&n: &usize| n > 0)
                .unwrap_or(default_runs)
        };
        Settings {
            quick,
            runs,
            json: std::env::args().any(|a| a == "--json"),
        }
    }
}

#[allow(dead_code)]
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
