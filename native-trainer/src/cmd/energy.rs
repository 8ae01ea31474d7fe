//! `ecodrive energy --trace FILE.csv [--regen]`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use ecodrive_core::ego::energy::{EnergyParams, trace_energy};

#[derive(clap::Args)]
pub struct Args {
    /// CSV of `t,v` rows (seconds, m/s), time strictly increasing; a header line is allowed.
    #[arg(long)]
    trace: PathBuf,
    /// Also print `recovered_j`, the energy regenerative braking gave back.
    #[arg(long)]
    regen: bool,
}

/// Parses `t,v` rows; errors name the file's line number.
pub fn parse_trace(text: &str) -> Result<Vec<(f64, f64)>> {
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let n = k + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 2 {
            bail!("line {n}: expected 2 fields `t,v`, found {}", fields.len());
        }
        let (t, v) = match (fields[0].parse::<f64>(), fields[1].parse::<f64>()) {
            (Ok(t), Ok(v)) => (t, v),
            _ if rows.is_empty() && k == 0 => continue, // a header line
            _ => bail!("line {n}: `{line}` is not two numbers"),
        };
        if !t.is_finite() {
            bail!("line {n}: time {t} is not finite");
        }
        if !v.is_finite() || v < 0.0 {
            bail!("line {n}: speed {v} must be finite and non-negative");
        }
        if let Some(&(t0, _)) = rows.last()
            && t <= t0
        {
            bail!("line {n}: time {t} does not increase (previous {t0})");
        }
        rows.push((t, v));
    }
    if rows.len() < 2 {
        bail!("the trace needs at least two samples");
    }
    Ok(rows)
}

pub fn run(args: Args) -> Result<()> {
    let text = std::fs::read_to_string(&args.trace)
        .with_context(|| format!("reading {}", args.trace.display()))?;
    let trace = parse_trace(&text).with_context(|| format!("in {}", args.trace.display()))?;
    let e = trace_energy(&EnergyParams::default(), &trace)?;
    let mut json = serde_json::json!({
        "distance_m": e.distance_m,
        "truncated_j": e.truncated_j,
        "regen_j": e.regen_j,
    });
    if args.regen {
        json["recovered_j"] = serde_json::json!(e.recovered_j);
    }
    println!("{json}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_line() {
        let e = parse_trace("t,v\n0,1\n1,2\n1,3\n").unwrap_err().to_string();
        assert!(e.contains("line 4"), "{e}");
        let e = parse_trace("0,1\n1,x\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = parse_trace("0,1\n1,-1\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("non-negative"), "{e}");
        let e = parse_trace("0,1\n1,inf\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = parse_trace("0,1,2\n").unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
    }

    #[test]
    fn header_and_comments_are_skipped() {
        assert_eq!(
            parse_trace("t,v\n# x\n0,1\n2,3\n").unwrap(),
            vec![(0.0, 1.0), (2.0, 3.0)]
        );
    }
}
