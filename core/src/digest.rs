//! Bit-exact fingerprints: FNV-1a over the bits of every value fed in. Used by the
//! determinism tests natively and in wasm, and by `ecodrive simulate --digest`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::policy::{Policy, run_episode};
use crate::{Result, Scenario, World, WorldConfig};

/// A running 64-bit FNV-1a hash.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Digest {
    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub fn value(&self) -> u64 {
        self.0
    }
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }

    /// Feeds one trajectory row per vehicle: the same fields as the trajectory CSV
    /// (`t,id,kind,lane,x,y,v,a,phase`), as bits.
    pub fn world_rows(&mut self, world: &World) {
        let t = world.time();
        let phase_of_step = world.last_phase();
        let lane_width = world.road().lane_width;
        for v in world.vehicles() {
            self.f64(t);
            self.u64(u64::from(v.id));
            self.bytes(v.kind.name().as_bytes());
            self.u64(v.nearest_lane(lane_width) as u64);
            self.f64(v.x);
            self.f64(v.y);
            self.f64(v.v);
            self.f64(v.a);
            self.bytes(phase_of_step.name().as_bytes());
        }
    }
}

/// The digest of a whole scenario run (every vehicle, every step, until the ego's run ends)
/// with traffic seed `seed` (ChaCha8). The determinism tests compare it natively and in wasm.
pub fn scenario_digest(
    cfg: &WorldConfig,
    scenario: Scenario,
    seed: u64,
    policy: &mut dyn Policy,
) -> Result<Digest> {
    let mut world = World::new(
        cfg,
        Some(scenario.entry()),
        &mut ChaCha8Rng::seed_from_u64(seed),
    )?;
    let mut digest = Digest::default();
    run_episode(&mut world, policy, |w| digest.world_rows(w))?;
    Ok(digest)
}
