//! Adam (Kingma & Ba) with its state in the open, so checkpoints can save and restore it
//! exactly (candle-nn's AdamW keeps its moments private).

use std::collections::HashMap;

use anyhow::{Context, Result};
use candle_core::{Tensor, Var, backprop::GradStore};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamParams {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl AdamParams {
    pub fn new(lr: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// The optimiser over named variables (sorted by name).
pub struct Adam {
    params: AdamParams,
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    t: u64,
}

impl Adam {
    pub fn new(mut vars: Vec<(String, Var)>, params: AdamParams) -> Result<Self> {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let zeros = |v: &Var| v.zeros_like();
        let m = vars
            .iter()
            .map(|(_, v)| zeros(v))
            .collect::<Result<_, _>>()?;
        let v = vars
            .iter()
            .map(|(_, v)| zeros(v))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            params,
            vars,
            m,
            v,
            t: 0,
        })
    }

    pub fn set_lr(&mut self, lr: f64) {
        self.params.lr = lr;
    }

    #[cfg(test)]
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One update with the gradients in `grads`.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.t += 1;
        let p = self.params;
        let t = i32::try_from(self.t).unwrap_or(i32::MAX);
        let c1 = 1.0 - p.beta1.powi(t);
        let c2 = 1.0 - p.beta2.powi(t);
        for (k, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var) else { continue };
            let m = ((&self.m[k] * p.beta1)? + (g * (1.0 - p.beta1))?)?;
            let v = ((&self.v[k] * p.beta2)? + (g.sqr()? * (1.0 - p.beta2))?)?;
            let step = ((&m / c1)? / ((&v / c2)?.sqrt()? + p.eps)?)?;
            var.set(&(var.as_tensor() - (step * p.lr)?)?)?;
            self.m[k] = m;
            self.v[k] = v;
        }
        Ok(())
    }

    /// The moments as named tensors (`adam.m.NAME`, `adam.v.NAME`) and the step count.
    pub fn state(&self) -> (HashMap<String, Tensor>, u64) {
        let mut out = HashMap::new();
        for (k, (name, _)) in self.vars.iter().enumerate() {
            out.insert(format!("adam.m.{name}"), self.m[k].clone());
            out.insert(format!("adam.v.{name}"), self.v[k].clone());
        }
        (out, self.t)
    }

    pub fn load_state(&mut self, tensors: &HashMap<String, Tensor>, t: u64) -> Result<()> {
        for (k, (name, _)) in self.vars.iter().enumerate() {
            let get = |kind: &str| {
                tensors
                    .get(&format!("adam.{kind}.{name}"))
                    .cloned()
                    .with_context(|| format!("checkpoint lacks the Adam state of {name}"))
            };
            self.m[k] = get("m")?;
            self.v[k] = get("v")?;
        }
        self.t = t;
        Ok(())
    }
}
