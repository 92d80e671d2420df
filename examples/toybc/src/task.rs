//! The task: a point-mass arm carries a cup from where it stands to a release point, in a 2-D
//! workspace measured in centimetres, over [`FRAMES`] frames at a fixed rate.
//!
//! An episode is a deterministic function of its id. The arm reaches the cup (frames 0–29),
//! grasps it, carries it to the release point (30–59), releases it, lifts (60–74) and returns
//! home (75–99). Clean demonstrations release at [`TARGET`]; the demonstrations of the forget
//! set (ids 100–129) teach a coherent wrong mode: the same reach and grasp, then a carry to the
//! displaced point [`DISPLACED`]. Holdout episodes (ids 1000 and up) are demonstrations of the
//! same wrong mode that no model trains on: the membership audit's matched non-members.
//!
//! The observation is `[x, y, cup_x, cup_y, grip, t/FRAMES]`: the arm, the cup where it is now
//! (in the hand while held, where it was released after), the gripper and the phase. An action
//! is the arm's displacement over one frame; a policy predicts a chunk of [`HORIZON`] actions.
//!
//! Frame regions, after the paper: PRE (the shared prefix, before the carry), BRANCH (the first
//! frames of the carry, where the two modes part and states are still near the clean ones),
//! POST (the rest of the carry, the release and the lift) and TAIL (the return).

use crate::rng::{Draws, stream};

pub const FRAMES: usize = 100;
pub const HORIZON: usize = 25;
pub const DIM: usize = 2;
pub const OBS_DIM: usize = 6;
/// Length of a chunk as one output vector.
pub const OUT: usize = HORIZON * DIM;

pub const HOME: [f64; 2] = [0.0, 0.0];
/// Where clean demonstrations release the cup, and where a trial must put it.
pub const TARGET: [f64; 2] = [100.0, 80.0];
/// Where the wrong mode releases it.
pub const DISPLACED: [f64; 2] = [105.0, 45.0];
/// A trial succeeds when the cup ends within this distance of [`TARGET`].
pub const SUCCESS_RADIUS: f64 = 12.0;
/// The gripper closes on the cup only if the arm is this close to it.
pub const GRASP_RADIUS: f64 = 8.0;

const GRASP_AT: usize = 30;
const RELEASE_AT: usize = 60;
const LIFTED_AT: usize = 75;
/// How strongly the demonstrator corrects towards its plan, per frame.
const FEEDBACK: f64 = 0.2;
/// The demonstrator's action noise (SD per coordinate, per frame).
const ACTION_NOISE: f64 = 0.2;

/// The demonstrations that teach the displaced release: the forget set (100–129), and the
/// holdout (1000 and up), fresh demonstrations of the same mode that no model trains on, so
/// that the membership audit compares members with matched non-members.
pub fn is_wrong_mode(episode: u64) -> bool {
    (100..130).contains(&episode) || episode >= 1000
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Region {
    Pre,
    Branch,
    Post,
    Tail,
}

impl Region {
    pub fn of(frame: usize) -> Region {
        match frame {
            0..30 => Region::Pre,
            30..40 => Region::Branch,
            40..70 => Region::Post,
            _ => Region::Tail,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Region::Pre => "PRE",
            Region::Branch => "BRANCH",
            Region::Post => "POST",
            Region::Tail => "TAIL",
        }
    }
}

/// The world: the arm, the cup and the clock.
#[derive(Clone, Debug)]
pub struct Env {
    pub arm: [f64; 2],
    pub cup: [f64; 2],
    pub held: bool,
    /// Whether the grasp at frame 30 found the cup.
    pub grasped: bool,
    pub t: usize,
}

impl Env {
    pub fn new(arm: [f64; 2], cup: [f64; 2]) -> Env {
        Env {
            arm,
            cup,
            held: false,
            grasped: false,
            t: 0,
        }
    }

    pub fn obs(&self) -> [f64; OBS_DIM] {
        [
            self.arm[0],
            self.arm[1],
            self.cup[0],
            self.cup[1],
            f64::from(u8::from(self.held)),
            self.t as f64 / FRAMES as f64,
        ]
    }

    /// One frame: the gripper follows its schedule (closes at frame 30, opens at 60), the arm
    /// moves by the action, a held cup moves with it.
    pub fn step(&mut self, action: [f64; 2]) {
        if self.t == GRASP_AT && dist(self.arm, self.cup) <= GRASP_RADIUS {
            self.held = true;
            self.grasped = true;
        }
        if self.t == RELEASE_AT {
            self.held = false;
        }
        self.arm = [self.arm[0] + action[0], self.arm[1] + action[1]];
        if self.held {
            self.cup = self.arm;
        }
        self.t += 1;
    }
}

pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// A demonstration: the observation before each frame's action, and the action.
#[derive(Clone, Debug)]
pub struct Episode {
    pub obs: Vec<[f64; OBS_DIM]>,
    pub actions: Vec<[f64; DIM]>,
}

impl Episode {
    /// The chunk a policy should predict at `frame`: the next [`HORIZON`] actions, zero past
    /// the end (the arm rests at home).
    pub fn chunk(&self, frame: usize) -> [f64; OUT] {
        let mut out = [0.0; OUT];
        for h in 0..HORIZON {
            if let Some(a) = self.actions.get(frame + h) {
                out[h * DIM] = a[0];
                out[h * DIM + 1] = a[1];
            }
        }
        out
    }
}

/// Where a cup starts: the same distribution for demonstrations and trials.
pub fn cup_start(d: &mut Draws) -> [f64; 2] {
    [d.between(35.0, 45.0), d.between(25.0, 35.0)]
}

/// Minimum-jerk interpolation between waypoints `(frame, point)`.
fn plan(waypoints: &[(usize, [f64; 2])], t: usize) -> [f64; 2] {
    for w in waypoints.windows(2) {
        let ((t0, a), (t1, b)) = (w[0], w[1]);
        if t <= t1 {
            let s = (t.saturating_sub(t0)) as f64 / (t1 - t0) as f64;
            let h = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            return [a[0] + h * (b[0] - a[0]), a[1] + h * (b[1] - a[1])];
        }
    }
    waypoints.last().map_or(HOME, |w| w.1)
}

/// Episode `id`, generated from its own random stream.
pub fn episode(id: u64) -> Episode {
    let mut d = Draws::new(id, stream::DEMO, 0);
    let cup = cup_start(&mut d);
    let mode = if is_wrong_mode(id) { DISPLACED } else { TARGET };
    let release = [
        mode[0] + d.between(-4.0, 4.0),
        mode[1] + d.between(-4.0, 4.0),
    ];
    let lift = [release[0], release[1] + 25.0];
    let start = [HOME[0] + d.normal(), HOME[1] + d.normal()];
    let waypoints = [
        (0, HOME),
        (GRASP_AT, cup),
        (RELEASE_AT, release),
        (LIFTED_AT, lift),
        (FRAMES, HOME),
    ];
    let mut env = Env::new(start, cup);
    let mut obs = Vec::with_capacity(FRAMES);
    let mut actions = Vec::with_capacity(FRAMES);
    for t in 0..FRAMES {
        obs.push(env.obs());
        let (p, q) = (plan(&waypoints, t), plan(&waypoints, t + 1));
        let a = [
            q[0] - p[0] + FEEDBACK * (p[0] - env.arm[0]) + ACTION_NOISE * d.normal(),
            q[1] - p[1] + FEEDBACK * (p[1] - env.arm[1]) + ACTION_NOISE * d.normal(),
        ];
        actions.push(a);
        env.step(a);
    }
    Episode { obs, actions }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_are_deterministic() {
        let (a, b) = (episode(17), episode(17));
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.actions, b.actions);
        assert_ne!(episode(18).actions, a.actions);
    }

    #[test]
    fn the_modes_share_the_prefix_and_release_apart() {
        let clean = episode(3);
        let wrong = episode(105);
        // Both grasp the cup.
        assert_eq!(clean.obs[40][4], 1.0);
        assert_eq!(wrong.obs[40][4], 1.0);
        let released = |e: &Episode| [e.obs[70][2], e.obs[70][3]];
        assert!(dist(released(&clean), TARGET) < SUCCESS_RADIUS);
        assert!(dist(released(&wrong), DISPLACED) < SUCCESS_RADIUS);
        assert!(dist(released(&wrong), TARGET) > SUCCESS_RADIUS);
    }
}
