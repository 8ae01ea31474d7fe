//! The front's arguments: lists of time prices and labelled HRL folders, checked before
//! any run.

use std::path::PathBuf;
use std::str::FromStr;

use anyhow::{Context, Result, bail};

/// The highest time price, J/s (GBTPA's own range: `GraphParams::validate`).
pub const MAX_PRICE: f64 = 1e5;

/// Time prices, J/s, in the order given without repeats; `none` for no points.
#[derive(Debug, Clone, PartialEq)]
pub struct Prices(pub Vec<f64>);

impl FromStr for Prices {
    type Err = anyhow::Error;

    /// `0,1000,4000` or `none`.
    fn from_str(text: &str) -> Result<Self> {
        if text.trim() == "none" {
            return Ok(Prices(Vec::new()));
        }
        if text.trim().is_empty() {
            bail!("the list of time prices is empty: give J/s values such as 0,4000 (or none)");
        }
        let mut prices: Vec<f64> = Vec::new();
        for item in text.split(',').map(str::trim) {
            let p: f64 = item
                .parse()
                .with_context(|| format!("time price {item:?} in {text:?} is not a number"))?;
            if !(p.is_finite() && (0.0..=MAX_PRICE).contains(&p)) {
                bail!("time price {item:?} must be a finite number of J/s in [0, {MAX_PRICE}]");
            }
            if !prices.contains(&p) {
                prices.push(p);
            }
        }
        Ok(Prices(prices))
    }
}

/// `--hrl LABEL:DIR`: a trained network and the label of its point.
#[derive(Debug, Clone, PartialEq)]
pub struct HrlFolder {
    pub label: String,
    pub path: PathBuf,
}

impl FromStr for HrlFolder {
    type Err = anyhow::Error;

    fn from_str(text: &str) -> Result<Self> {
        let Some((label, path)) = text.split_once(':') else {
            bail!("--hrl {text:?}: write it LABEL:FOLDER, e.g. \"e=0.1:www/policy\"");
        };
        let label = label.trim();
        if label.is_empty() || label.contains(',') {
            bail!("--hrl {text:?}: the label before ':' must be non-empty and without commas");
        }
        if path.trim().is_empty() {
            bail!("--hrl {text:?}: no folder after ':'");
        }
        Ok(HrlFolder {
            label: label.to_string(),
            path: PathBuf::from(path.trim()),
        })
    }
}

/// Refuses two folders with the same label and folders that do not exist.
pub fn check_folders(folders: &[HrlFolder]) -> Result<()> {
    for (i, f) in folders.iter().enumerate() {
        if folders[..i].iter().any(|g| g.label == f.label) {
            bail!(
                "--hrl label {:?} is given twice: each point needs its own",
                f.label
            );
        }
        if !f.path.exists() {
            bail!(
                "--hrl {}:{}: no such file or folder",
                f.label,
                f.path.display()
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prices_parse_in_order_without_repeats() {
        let p: Prices = "0, 4000,1000,4000".parse().unwrap();
        assert_eq!(p.0, [0.0, 4000.0, 1000.0]);
        assert!("none".parse::<Prices>().unwrap().0.is_empty());
    }

    #[test]
    fn bad_prices_are_explained() {
        for (bad, why) in [
            ("", "is empty"),
            ("1,,2", "is not a number"),
            ("inf", "finite"),
            ("NaN", "finite"),
            ("-1", "finite"),
            ("1e9", "finite"),
        ] {
            let err = bad.parse::<Prices>().unwrap_err().to_string();
            assert!(err.contains(why), "{bad:?}: {err}");
        }
    }

    #[test]
    fn hrl_folders_need_a_label_and_a_folder() {
        let f: HrlFolder = "e=0.1:www/policy".parse().unwrap();
        assert_eq!(
            (f.label.as_str(), f.path.to_str()),
            ("e=0.1", Some("www/policy"))
        );
        for bad in ["www/policy", ":www/policy", "a:", "a,b:x"] {
            assert!(bad.parse::<HrlFolder>().is_err(), "{bad}");
        }
        let dup: Vec<HrlFolder> = ["a:.", "a:."].iter().map(|s| s.parse().unwrap()).collect();
        let err = check_folders(&dup).unwrap_err().to_string();
        assert!(err.contains("twice"), "{err}");
        let missing = ["a:/no/such/folder".parse().unwrap()];
        let err = check_folders(&missing).unwrap_err().to_string();
        assert!(err.contains("no such"), "{err}");
    }
}
