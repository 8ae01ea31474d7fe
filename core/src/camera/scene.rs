//! What the camera sees, decoupled from the world so scenes can also be built by hand.

use crate::config::RoadConfig;
use crate::error::{Error, Result};
use crate::world::{Kind, Phase, STOPPED, VehicleType, World};

/// Deceleration above which a vehicle shows brake lights, m/s^2.
const BRAKE_LIGHTS: f64 = 0.5;

/// The road as the camera draws it.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadGeometry {
    pub lanes: usize,
    pub lane_width: f64,
    /// x of the stop line (its downstream edge), m.
    pub stop_line: f64,
    /// Lane lines are solid (no changing lanes) this far before the stop line, m.
    pub no_change_zone: f64,
    pub vehicle_length: f64,
    pub vehicle_width: f64,
}

impl From<&RoadConfig> for RoadGeometry {
    fn from(r: &RoadConfig) -> Self {
        Self {
            lanes: r.lanes,
            lane_width: r.lane_width,
            stop_line: r.stop_line,
            no_change_zone: r.no_change_zone,
            vehicle_length: r.vehicle_length,
            vehicle_width: r.vehicle_width,
        }
    }
}

impl RoadGeometry {
    /// Lateral centre of lane `k`, m from the left road edge.
    pub fn lane_centre(&self, k: usize) -> f64 {
        self.lane_width * (k as f64 + 0.5)
    }

    pub fn width(&self) -> f64 {
        self.lane_width * self.lanes as f64
    }
}

/// One vehicle in view (never the ego): front bumper x, lateral centre y, as in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneVehicle {
    pub kind: VehicleType,
    pub x: f64,
    pub y: f64,
    /// Brake lights on (decelerating, or standing).
    pub braking: bool,
}

/// Everything one frame shows: the road, the ego's pose (the camera rides on it), the
/// signal's phase and the other vehicles.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub road: RoadGeometry,
    /// The ego's front bumper x and lateral centre y, m.
    pub ego_x: f64,
    pub ego_y: f64,
    pub phase: Phase,
    pub vehicles: Vec<SceneVehicle>,
    /// Draw the fixed roadside trees and buildings (on by default).
    pub scenery: bool,
}

impl Scene {
    /// An empty road with the ego's front bumper at `ego_x` in lane `lane`.
    pub fn new(road: &RoadConfig, ego_x: f64, lane: usize, phase: Phase) -> Self {
        let road = RoadGeometry::from(road);
        Self {
            ego_y: road.lane_centre(lane),
            road,
            ego_x,
            phase,
            vehicles: Vec::new(),
            scenery: true,
        }
    }

    /// The eye's position (x, y) on the road, m.
    pub fn eye(&self) -> (f64, f64) {
        (self.ego_x - super::SEAT_BEHIND_BUMPER, self.ego_y)
    }

    /// Adds a vehicle with its front bumper at `x`, centred in `lane`.
    pub fn add(&mut self, kind: VehicleType, lane: usize, x: f64, braking: bool) -> &mut Self {
        let y = self.road.lane_centre(lane);
        self.vehicles.push(SceneVehicle {
            kind,
            x,
            y,
            braking,
        });
        self
    }

    /// The world as the ego's camera sees it now.
    pub fn from_world(world: &World) -> Result<Self> {
        let mut scene = Self::new(world.road(), 0.0, 0, world.spat().phase);
        scene.update(world)?;
        Ok(scene)
    }

    /// Refills this scene from the world, reusing its storage.
    pub fn update(&mut self, world: &World) -> Result<()> {
        let ego = world.ego_vehicle().ok_or(Error::NoEgo)?;
        self.road = RoadGeometry::from(world.road());
        self.ego_x = ego.x;
        self.ego_y = ego.y;
        self.phase = world.spat().phase;
        self.vehicles.clear();
        self.vehicles
            .extend(world.vehicles().iter().filter_map(|v| match v.kind {
                Kind::Ego => None,
                Kind::Background(kind) => Some(SceneVehicle {
                    kind,
                    x: v.x,
                    y: v.y,
                    braking: v.a < -BRAKE_LIGHTS || v.v < STOPPED,
                }),
            }));
        Ok(())
    }

    /// A fixed scene with every element in view: all five types near and far, one changing
    /// lanes, one hidden behind another, brake lights, the stop line, the signal on red, and
    /// the ego itself between lanes. The golden digest tests render it natively and in wasm.
    pub fn reference() -> Self {
        let road = RoadConfig::default();
        let mut s = Self::new(&road, 452.0, 2, Phase::Red);
        s.ego_y += 0.6;
        s.add(VehicleType::C, 2, 466.0, true)
            .add(VehicleType::F, 2, 478.0, true)
            .add(VehicleType::A, 1, 461.5, false)
            .add(VehicleType::B, 3, 470.0, true)
            .add(VehicleType::D, 4, 495.0, true)
            .add(VehicleType::A, 0, 505.0, true)
            .add(VehicleType::B, 1, 455.0, false)
            .add(VehicleType::C, 4, 449.0, false)
            .add(VehicleType::D, 0, 540.0, false)
            .add(VehicleType::F, 3, 620.0, false);
        // One vehicle halfway between lanes 3 and 4.
        s.vehicles.push(SceneVehicle {
            kind: VehicleType::A,
            x: 488.0,
            y: road.lane_width * 4.0,
            braking: false,
        });
        s
    }
}
