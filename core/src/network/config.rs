//! Network sizes and their named presets.

use serde::{Deserialize, Serialize};

use crate::agent::action::ACTION_COUNT;
use crate::agent::obs::STACK;
use crate::ego::sensors::OBS_LEN;
use crate::error::{Error, Result};

/// Side of the preprocessed camera frame, pixels.
pub const IMAGE_SIDE: usize = 80;
/// Channels of the stacked camera input: [`STACK`] RGB frames.
pub const IMAGE_CHANNELS: usize = 3 * STACK;

/// The camera stream's three convolutions: (kernel, stride) are the paper's; the channel
/// counts come from the preset.
pub const CONV_GEOMETRY: [(usize, usize); 3] = [(8, 4), (4, 2), (3, 1)];

/// The sizes of the multi-stream Dueling network.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    /// Output channels of the three convolutions; None = the vector-only variant (no
    /// camera stream).
    pub conv: Option<[usize; 3]>,
    /// Hidden size of the LSTM over the stacked observation vectors.
    pub lstm: usize,
    /// Widths of the hidden layers of each of the two dense streams (V and A).
    pub dense: Vec<usize>,
}

/// Named presets. `paper` is the paper's table; `cpu` is sized so a whole training run
/// fits a 2-core machine in under two hours; `smoke` is tiny, for tests; `vector` is the
/// `cpu` preset without the camera stream (ablations).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    Paper,
    Cpu,
    Smoke,
    Vector,
}

impl Preset {
    pub const ALL: [Preset; 4] = [Preset::Paper, Preset::Cpu, Preset::Smoke, Preset::Vector];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Cpu => "cpu",
            Preset::Smoke => "smoke",
            Preset::Vector => "vector",
        }
    }

    pub fn parse(name: &str) -> Result<Preset> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| Error::range("preset", name, "one of paper, cpu, smoke, vector"))
    }

    pub fn net(self) -> NetConfig {
        match self {
            Preset::Paper => NetConfig {
                conv: Some([32, 64, 64]),
                lstm: 1024,
                dense: vec![1024, 256, 128],
            },
            Preset::Cpu => NetConfig {
                conv: Some([16, 32, 32]),
                lstm: 128,
                dense: vec![256, 128],
            },
            Preset::Smoke => NetConfig {
                conv: Some([4, 8, 8]),
                lstm: 16,
                dense: vec![32],
            },
            Preset::Vector => NetConfig {
                conv: None,
                lstm: 128,
                dense: vec![256, 128],
            },
        }
    }
}

impl NetConfig {
    /// Checks every size is usable.
    pub fn validate(&self) -> Result<()> {
        if let Some(c) = self.conv
            && c.contains(&0)
        {
            return Err(Error::range("conv", format!("{c:?}"), "channels >= 1"));
        }
        if self.lstm == 0 {
            return Err(Error::range("lstm", self.lstm, ">= 1"));
        }
        if self.dense.contains(&0) {
            return Err(Error::range(
                "dense",
                format!("{:?}", self.dense),
                "widths >= 1",
            ));
        }
        Ok(())
    }

    /// Length of the flattened camera features (0 for the vector-only variant).
    pub fn image_features(&self) -> usize {
        let Some(c) = self.conv else { return 0 };
        let side = CONV_GEOMETRY
            .iter()
            .fold(IMAGE_SIDE, |s, &(k, st)| super::conv::out_len(s, k, st));
        side * side * c[2]
    }

    /// Length of the concatenated features the dense streams read.
    pub fn features(&self) -> usize {
        self.image_features() + self.lstm
    }

    /// Number of trainable scalars.
    pub fn parameter_count(&self) -> usize {
        let mut n = 0;
        if let Some(c) = self.conv {
            let ins = [IMAGE_CHANNELS, c[0], c[1]];
            for ((&i, &o), &(k, _)) in ins.iter().zip(&c).zip(&CONV_GEOMETRY) {
                n += o * i * k * k + o;
            }
        }
        n += 4 * self.lstm * (OBS_LEN + self.lstm) + 8 * self.lstm;
        for out in [1, ACTION_COUNT] {
            let mut i = self.features();
            for &w in &self.dense {
                n += i * w + w;
                i = w;
            }
            n += i * out + out;
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse_by_name_and_the_paper_preset_is_the_papers_table() {
        for p in Preset::ALL {
            assert_eq!(Preset::parse(p.name()).unwrap(), p);
            p.net().validate().unwrap();
        }
        assert!(
            Preset::parse("huge")
                .unwrap_err()
                .to_string()
                .contains("preset")
        );
        let paper = Preset::Paper.net();
        assert_eq!(paper.conv, Some([32, 64, 64]));
        assert_eq!(
            (paper.lstm, paper.dense.clone()),
            (1024, vec![1024, 256, 128])
        );
        // 80 -> 19 -> 8 -> 6 pixels.
        assert_eq!(paper.image_features(), 6 * 6 * 64);
        assert_eq!(Preset::Vector.net().image_features(), 0);
    }
}
