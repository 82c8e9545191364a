//! Batched data: [`Data`] holds `nworld` worlds as [`Block`]s of
//! `R::LANES` worlds, structure of arrays, MuJoCo's `mjData` field names.

use std::sync::Arc;

use crate::check::PhysicsError;
use crate::consts::Consts;
use crate::model::Model;
use crate::real::Real;

/// All `mjData` fields the step uses, for one block of `R::LANES` worlds
/// (lane `l` of every value is world `l` of the block). Shapes are given per
/// world; vectors of 3/4/6/9/10 are arrays as MuJoCo stores them. Derived
/// quantities (`xpos` ... `qfrc_smooth`, `qacc`) belong to the state before
/// the last `step`, as in MuJoCo.
#[derive(Clone, Debug)]
#[allow(non_snake_case)]
pub struct Block<R: Real> {
    /// the model's constants in `R`, shared by all blocks of a `Data`
    pub(crate) consts: Arc<Consts<R>>,
    /// time: simulation time of each lane (LANES)
    pub time: Vec<f64>,
    /// diverged: per lane, set (sticky) when a `qpos`/`qvel`/`qacc` entry of
    /// that world became NaN or exceeded 1e10 in magnitude (MuJoCo's
    /// `mjWARN_BADQPOS`/`BADQVEL`/`BADQACC`); cleared by `set_world`
    pub diverged: Vec<bool>,
    /// qpos: joint positions (nq)
    pub qpos: Vec<R>,
    /// qvel: joint velocities (nv)
    pub qvel: Vec<R>,
    /// ctrl: controls as given by the user, never modified (nu)
    pub ctrl: Vec<R>,
    /// qacc: acceleration, as MuJoCo reports it after `mj_step` (nv): the
    /// constrained acceleration of the pre-step state with Euler, the
    /// RK4-weighted acceleration `(qvel' - qvel) / h` with RK4
    pub qacc: Vec<R>,
    /// qacc_smooth: unconstrained acceleration M^-1 qfrc_smooth (nv)
    pub qacc_smooth: Vec<R>,
    /// qacc_warmstart: the constraint solver's warm start, the solver's
    /// result of the last forward pass (nv); set by the user together with
    /// the state to reproduce a MuJoCo step exactly
    pub qacc_warmstart: Vec<R>,
    /// qfrc_constraint: constraint forces in joint space, `J' efc_force` (nv)
    pub qfrc_constraint: Vec<R>,
    /// qfrc_bias: Coriolis, centrifugal and gravity forces (nv)
    pub qfrc_bias: Vec<R>,
    /// qfrc_passive: spring and damper forces (nv)
    pub qfrc_passive: Vec<R>,
    /// qfrc_actuator: actuator forces in joint space (nv)
    pub qfrc_actuator: Vec<R>,
    /// qfrc_smooth: qfrc_passive - qfrc_bias + qfrc_actuator (nv)
    pub qfrc_smooth: Vec<R>,
    /// actuator_force: actuator force (clamped ctrl times gain 1) (nu)
    pub actuator_force: Vec<R>,
    /// xpos: body frame positions, world frame (nbody x 3)
    pub xpos: Vec<[R; 3]>,
    /// xquat: body frame orientations (nbody x 4)
    pub xquat: Vec<[R; 4]>,
    /// xmat: body frame orientations, row-major (nbody x 9)
    pub xmat: Vec<[R; 9]>,
    /// xipos: body centres of mass (nbody x 3)
    pub xipos: Vec<[R; 3]>,
    /// ximat: body principal inertia frames (nbody x 9)
    pub ximat: Vec<[R; 9]>,
    /// xanchor: joint anchors, world frame (njnt x 3)
    pub xanchor: Vec<[R; 3]>,
    /// xaxis: joint axes, world frame (njnt x 3)
    pub xaxis: Vec<[R; 3]>,
    /// geom_xpos: geom positions, world frame (ngeom x 3)
    pub geom_xpos: Vec<[R; 3]>,
    /// geom_xmat: geom orientations, row-major (ngeom x 9)
    pub geom_xmat: Vec<[R; 9]>,
    /// contact: the contact slots of the model's candidate pairs, per lane
    /// (see [`crate::collision`])
    pub contact: crate::collision::Contacts<R>,
    /// subtree_com: centre of mass of each subtree (nbody x 3)
    pub subtree_com: Vec<[R; 3]>,
    /// cinert: body inertia in the com-based frame of its root (nbody x 10)
    pub cinert: Vec<[R; 10]>,
    /// crb: composite rigid-body inertia (nbody x 10)
    pub crb: Vec<[R; 10]>,
    /// cdof: dof motion axes in com-based frames (nv x 6)
    pub cdof: Vec<[R; 6]>,
    /// cdof_dot: time derivative of cdof (nv x 6)
    pub cdof_dot: Vec<[R; 6]>,
    /// cvel: body spatial velocities, com-based (nbody x 6)
    pub cvel: Vec<[R; 6]>,
    /// cacc: body spatial accelerations of the bias RNE (nbody x 6)
    pub cacc: Vec<[R; 6]>,
    /// cfrc_body: body spatial forces of the bias RNE (nbody x 6)
    pub cfrc_body: Vec<[R; 6]>,
    /// cfrc_ext: external (contact) forces per body, com-based torque:force
    /// (nbody x 6); computed only by [`crate::smooth::rne_post_constraint`]
    /// (as MuJoCo computes it only in `mj_rnePostConstraint`), zero until then
    pub cfrc_ext: Vec<[R; 6]>,
    /// qM: joint-space inertia in MuJoCo's sparse layout (nM): row `i`
    /// holds `M(i, i)` then `M(i, j)` for the ancestor dofs `j` of `i`,
    /// nearest first, from `Consts::m_adr[i]` (see `Consts::m_col`)
    pub qM: Vec<R>,
    /// qLD: L'DL factor of qM, same layout (nM); D on the diagonal
    pub qLD: Vec<R>,
    /// qLDiagInv: 1 / diag(D) (nv)
    pub qLDiagInv: Vec<R>,
    /// qH: M + h diag(damping), factorised like qLD (nM)
    pub qH: Vec<R>,
    /// qHDiagInv: 1 / diag of qH's D (nv)
    pub qHDiagInv: Vec<R>,
    /// the acceleration the Euler step integrates (nv): qacc, or
    /// (M + h D)^-1 (qfrc_smooth + qfrc_constraint) with implicit damping
    /// (scratch)
    pub qacc_euler: Vec<R>,
    /// the constraint rows of the model (`Consts::rows`), per lane
    pub efc: crate::constraint::Efc<R>,
    /// the Newton solver's scratch
    pub solver: crate::solver::SolverScratch<R>,
    /// RK4's stage storage (empty with Euler)
    pub rk4: crate::integrate::Rk4Scratch<R>,
}

#[allow(non_snake_case)]
impl<R: Real> Block<R> {
    /// A block with every lane at the model's reference state (qpos0, zero
    /// velocity and control, time 0).
    pub fn new(consts: Arc<Consts<R>>) -> Self {
        let c = &*consts;
        let (nq, nv, nu, nb) = (c.nq, c.nv, c.nu, c.nbody);
        let z = R::default();
        let qpos = c.qpos0_f64.iter().map(|&x| R::splat(x)).collect();
        let nm = c.nm;
        let njnt = c.jnt.len();
        let mut eye = [z; 9];
        eye[0] = R::splat(1.0);
        eye[4] = R::splat(1.0);
        eye[8] = R::splat(1.0);
        let q1 = [R::splat(1.0), z, z, z];
        let _ = nq;
        let mut b = Block {
            time: vec![0.0; R::LANES],
            diverged: vec![false; R::LANES],
            qpos,
            qvel: vec![z; nv],
            ctrl: vec![z; nu],
            qacc: vec![z; nv],
            qacc_smooth: vec![z; nv],
            qacc_warmstart: vec![z; nv],
            qfrc_constraint: vec![z; nv],
            qfrc_bias: vec![z; nv],
            qfrc_passive: vec![z; nv],
            qfrc_actuator: vec![z; nv],
            qfrc_smooth: vec![z; nv],
            actuator_force: vec![z; nu],
            xpos: vec![[z; 3]; nb],
            xquat: vec![q1; nb],
            xmat: vec![eye; nb],
            xipos: vec![[z; 3]; nb],
            ximat: vec![eye; nb],
            xanchor: vec![[z; 3]; njnt],
            xaxis: vec![[z; 3]; njnt],
            geom_xpos: vec![[z; 3]; c.geom.len()],
            geom_xmat: vec![[z; 9]; c.geom.len()],
            contact: crate::collision::Contacts::new(c),
            subtree_com: vec![[z; 3]; nb],
            cinert: vec![[z; 10]; nb],
            crb: vec![[z; 10]; nb],
            cdof: vec![[z; 6]; nv],
            cdof_dot: vec![[z; 6]; nv],
            cvel: vec![[z; 6]; nb],
            cacc: vec![[z; 6]; nb],
            cfrc_body: vec![[z; 6]; nb],
            cfrc_ext: vec![[z; 6]; nb],
            qM: vec![z; nm],
            qLD: vec![z; nm],
            qLDiagInv: vec![z; nv],
            qH: vec![z; nm],
            qHDiagInv: vec![z; nv],
            qacc_euler: vec![z; nv],
            efc: crate::constraint::Efc::new(c),
            solver: crate::solver::SolverScratch::new(c),
            rk4: crate::integrate::Rk4Scratch::new(c),
            consts: consts.clone(),
        };
        crate::smooth::world_geom_frames(c, &mut b);
        b
    }

    /// The model constants this block was built with.
    pub fn consts(&self) -> &Consts<R> {
        &self.consts
    }

    /// Puts lane `i` in state (`qpos`, `qvel`) with zero `ctrl`, zero
    /// `qacc_warmstart`, zero `cfrc_ext` and time 0 (as `mj_resetData`
    /// leaves them), and
    /// clears its `diverged` flag. Derived quantities are refreshed by
    /// the next `forward`/`step`.
    ///
    /// # Panics
    /// If `i >= R::LANES` or the slices are not `nq` / `nv` long.
    pub fn set_world(&mut self, i: usize, qpos: &[f64], qvel: &[f64]) {
        assert!(i < R::LANES, "lane {i} out of range (LANES = {})", R::LANES);
        assert_eq!(qpos.len(), self.qpos.len(), "qpos must have nq entries");
        assert_eq!(qvel.len(), self.qvel.len(), "qvel must have nv entries");
        for (d, &s) in self.qpos.iter_mut().zip(qpos) {
            d.set_lane_f64(i, s);
        }
        for (d, &s) in self.qvel.iter_mut().zip(qvel) {
            d.set_lane_f64(i, s);
        }
        for d in self.ctrl.iter_mut() {
            d.set_lane_f64(i, 0.0);
        }
        for d in self.qacc_warmstart.iter_mut() {
            d.set_lane_f64(i, 0.0);
        }
        for f in self.cfrc_ext.iter_mut() {
            for d in f.iter_mut() {
                d.set_lane_f64(i, 0.0);
            }
        }
        self.time[i] = 0.0;
        self.diverged[i] = false;
    }

    /// Whether lane `i` has diverged (see the `diverged` field).
    pub fn diverged(&self, i: usize) -> bool {
        self.diverged[i]
    }

    /// Bit `l` set for every diverged lane.
    pub fn diverged_mask(&self) -> u64 {
        self.diverged
            .iter()
            .enumerate()
            .fold(0, |m, (l, &d)| m | ((d as u64) << l))
    }
}

// region: data
/// Batched data for `nworld` worlds, structure of arrays in blocks of
/// `R::LANES` worlds: world `w` lives in block `w / LANES`, lane
/// `w % LANES`. Padding lanes of the last block hold valid states (qpos0)
/// and are simulated but ignored. Preallocated once.
#[derive(Clone, Debug)]
pub struct Data<R: Real> {
    /// nworld: number of worlds
    pub nworld: usize,
    /// the blocks, `ceil(nworld / LANES)` of them
    pub blocks: Vec<Block<R>>,
    /// the model's constants in `R` (shared with every block)
    pub consts: Arc<Consts<R>>,
    /// per chunk of [`crate::CHUNK_BLOCKS`] blocks, the scratch block into
    /// which [`crate::step_batch`] packs the chunk's worlds that have
    /// constraint rows for the solver (none for a model without rows)
    pub solve: Vec<Block<R>>,
}
// endregion

macro_rules! vec_getter {
    ($(#[$doc:meta] $name:ident),* $(,)?) => {
        $(
            #[$doc]
            pub fn $name(&self, w: usize) -> Vec<f64> {
                let (b, l) = self.locate(w);
                self.blocks[b].$name.iter().map(|x| x.lane(l).into()).collect()
            }
        )*
    };
}

macro_rules! arr_getter {
    ($(#[$doc:meta] $name:ident: $n:expr),* $(,)?) => {
        $(
            #[$doc]
            pub fn $name(&self, w: usize) -> Vec<[f64; $n]> {
                let (b, l) = self.locate(w);
                self.blocks[b]
                    .$name
                    .iter()
                    .map(|a| core::array::from_fn(|k| a[k].lane(l).into()))
                    .collect()
            }
        )*
    };
}

#[allow(non_snake_case)]
impl<R: Real> Data<R> {
    /// Preallocates `nworld` worlds at the model's reference state.
    /// Rejects models using features the engine does not simulate (see
    /// [`Model::check_supported`]: e.g. limited joints, contacts).
    pub fn new(m: &Model, nworld: usize) -> Result<Self, PhysicsError> {
        if nworld == 0 {
            return Err(PhysicsError::NoWorlds);
        }
        m.check_supported()?;
        let consts = Arc::new(Consts::new(m));
        let nblock = nworld.div_ceil(R::LANES);
        let blocks = (0..nblock).map(|_| Block::new(consts.clone())).collect();
        let nsolve = if consts.rows.is_empty() || nblock < 2 {
            0
        } else {
            nblock.div_ceil(crate::CHUNK_BLOCKS)
        };
        let solve = (0..nsolve).map(|_| Block::new(consts.clone())).collect();
        Ok(Data {
            nworld,
            blocks,
            consts,
            solve,
        })
    }

    /// (block, lane) of world `w`.
    ///
    /// # Panics
    /// If `w >= nworld`.
    pub fn locate(&self, w: usize) -> (usize, usize) {
        assert!(
            w < self.nworld,
            "world {w} out of range (nworld = {})",
            self.nworld
        );
        (w / R::LANES, w % R::LANES)
    }

    vec_getter! {
        /// qpos of world `w` (nq)
        qpos,
        /// qvel of world `w` (nv)
        qvel,
        /// ctrl of world `w` (nu)
        ctrl,
        /// qacc of world `w` (nv)
        qacc,
        /// qacc_smooth of world `w` (nv)
        qacc_smooth,
        /// qacc_warmstart of world `w` (nv)
        qacc_warmstart,
        /// qfrc_constraint of world `w` (nv)
        qfrc_constraint,
        /// qfrc_bias of world `w` (nv)
        qfrc_bias,
        /// qfrc_passive of world `w` (nv)
        qfrc_passive,
        /// qfrc_actuator of world `w` (nv)
        qfrc_actuator,
        /// qfrc_smooth of world `w` (nv)
        qfrc_smooth,
        /// actuator_force of world `w` (nu)
        actuator_force,
    }

    arr_getter! {
        /// xpos of world `w` (nbody x 3, world body first)
        xpos: 3,
        /// xquat of world `w` (nbody x 4)
        xquat: 4,
        /// xipos of world `w` (nbody x 3)
        xipos: 3,
        /// xmat of world `w` (nbody x 9)
        xmat: 9,
        /// subtree_com of world `w` (nbody x 3)
        subtree_com: 3,
        /// cinert of world `w` (nbody x 10)
        cinert: 10,
        /// cdof of world `w` (nv x 6)
        cdof: 6,
        /// cvel of world `w` (nbody x 6)
        cvel: 6,
        /// geom_xpos of world `w` (ngeom x 3)
        geom_xpos: 3,
        /// geom_xmat of world `w` (ngeom x 9)
        geom_xmat: 9,
    }

    /// The full symmetric inertia matrix of world `w` (nv x nv, row-major;
    /// MuJoCo's `mj_fullM`), armature included.
    pub fn full_m(&self, w: usize) -> Vec<Vec<f64>> {
        let (b, l) = self.locate(w);
        let nv = self.consts.nv;
        let qm = &self.blocks[b].qM;
        let c = &self.consts;
        let mut out = vec![vec![0.0; nv]; nv];
        for i in 0..nv {
            for k in 0..c.m_num[i] {
                let j = c.m_col[c.m_adr[i] + k];
                let x: f64 = qm[c.m_adr[i] + k].lane(l).into();
                out[i][j] = x;
                out[j][i] = x;
            }
        }
        out
    }

    /// Simulation time of world `w`.
    pub fn time(&self, w: usize) -> f64 {
        let (b, l) = self.locate(w);
        self.blocks[b].time[l]
    }

    /// Whether world `w` has diverged (NaN/inf or |x| > 1e10 in its state).
    pub fn diverged(&self, w: usize) -> bool {
        let (b, l) = self.locate(w);
        self.blocks[b].diverged[l]
    }

    /// Ids of all diverged worlds (padding lanes excluded).
    pub fn diverged_worlds(&self) -> Vec<usize> {
        (0..self.nworld).filter(|&w| self.diverged(w)).collect()
    }

    /// Sets qpos of world `w`.
    ///
    /// # Panics
    /// If `w >= nworld` or `qpos.len() != nq`.
    pub fn set_qpos(&mut self, w: usize, qpos: &[f64]) {
        let (b, l) = self.locate(w);
        let d = &mut self.blocks[b].qpos;
        assert_eq!(qpos.len(), d.len(), "qpos must have nq entries");
        d.iter_mut()
            .zip(qpos)
            .for_each(|(x, &v)| x.set_lane_f64(l, v));
    }

    /// Sets qvel of world `w`.
    ///
    /// # Panics
    /// If `w >= nworld` or `qvel.len() != nv`.
    pub fn set_qvel(&mut self, w: usize, qvel: &[f64]) {
        let (b, l) = self.locate(w);
        let d = &mut self.blocks[b].qvel;
        assert_eq!(qvel.len(), d.len(), "qvel must have nv entries");
        d.iter_mut()
            .zip(qvel)
            .for_each(|(x, &v)| x.set_lane_f64(l, v));
    }

    /// Sets qacc_warmstart of world `w` (the solver's warm start for the
    /// next step).
    ///
    /// # Panics
    /// If `w >= nworld` or `qacc.len() != nv`.
    pub fn set_qacc_warmstart(&mut self, w: usize, qacc: &[f64]) {
        let (b, l) = self.locate(w);
        let d = &mut self.blocks[b].qacc_warmstart;
        assert_eq!(qacc.len(), d.len(), "qacc_warmstart must have nv entries");
        d.iter_mut()
            .zip(qacc)
            .for_each(|(x, &v)| x.set_lane_f64(l, v));
    }

    /// Sets ctrl of world `w` (raw: clamping happens inside the step).
    ///
    /// # Panics
    /// If `w >= nworld` or `ctrl.len() != nu`.
    pub fn set_ctrl(&mut self, w: usize, ctrl: &[f64]) {
        let (b, l) = self.locate(w);
        let d = &mut self.blocks[b].ctrl;
        assert_eq!(ctrl.len(), d.len(), "ctrl must have nu entries");
        d.iter_mut()
            .zip(ctrl)
            .for_each(|(x, &v)| x.set_lane_f64(l, v));
    }

    /// Puts world `w` in state (`qpos`, `qvel`), zero ctrl, time 0, and
    /// clears its diverged flag (see [`Block::set_world`]).
    pub fn set_world(&mut self, w: usize, qpos: &[f64], qvel: &[f64]) {
        let (b, l) = self.locate(w);
        self.blocks[b].set_world(l, qpos, qvel);
    }

    /// Resets world `w` to the model's reference state (qpos0, zero qvel).
    pub fn reset_world(&mut self, w: usize) {
        let qpos0 = self.consts.qpos0_f64.clone();
        let qvel = vec![0.0; self.consts.nv];
        self.set_world(w, &qpos0, &qvel);
    }
}
