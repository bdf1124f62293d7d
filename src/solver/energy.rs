//! The energy ledger: every energy of the bodies at the current full step, each computed on
//! its own, so that their sum against the initial kinetic energy is a real check.

use super::Simulation;

/// Energy that left the bodies' kinetic and strain energy through other channels (J).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyLedger {
    /// Kinetic energy removed by kinematic wall constraints and prescribed motions.
    pub wall: f64,
    /// Work absorbed by kernel contact, see [`Energies::contact`].
    pub contact: f64,
    /// Potential energy of gravity, see [`Energies::gravity`].
    pub gravity: f64,
    /// Work of the VC correction, see [`Energies::vc_correction`].
    pub vc_correction: f64,
    /// Work dissipated by the bulk viscosity, see [`Energies::viscous`].
    pub viscous: f64,
}

impl EnergyLedger {
    /// Its energies in declaration order (to be summed over ranks,
    /// [`super::Simulation::assembled`]).
    pub fn to_array(&self) -> [f64; 5] {
        let Self {
            wall,
            contact,
            gravity,
            vc_correction,
            viscous,
        } = *self;
        [wall, contact, gravity, vc_correction, viscous]
    }

    /// The ledger of [`Self::to_array`]'s numbers.
    pub fn from_array([wall, contact, gravity, vc_correction, viscous]: [f64; 5]) -> Self {
        Self {
            wall,
            contact,
            gravity,
            vc_correction,
            viscous,
        }
    }
}

/// The energies at the current full step (J), each computed on its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Energies {
    /// `sum 1/2 m |v^n|^2` with `v^n` the mean of the two half-step velocities.
    pub kinetic: f64,
    /// `sum V (p^2 / 2K + s:s / 4G)`; for a Mie–Grüneisen material its internal energy less
    /// its plastic work ([`crate::material::Material::stored_energy`]).
    pub elastic: f64,
    /// Plastic work, `sum_steps sum V K(ep) dep`.
    pub plastic: f64,
    /// Work done on the stabilisation stresses of NSNI/MSNNI (stored, and dissipated where
    /// their stress points flow plastically), `sum_steps sum_L sum_k W_Lk sigma^s_Lk :
    /// D^s_Lk dt` with the mid-step stabilisation stress; zero for the other schemes.
    pub stabilisation: f64,
    /// Work absorbed by wall constraints and by the prescriptions of prescribed rigid
    /// bodies (what it takes to keep their velocity).
    pub wall: f64,
    /// Work absorbed by kernel contact, `-sum_steps sum_I f^c_I . v^n_I dt`: the energy
    /// stored in the contact layer plus what friction dissipates and what a released layer
    /// gives up.
    pub contact: f64,
    /// Potential energy of gravity relative to the start, `-sum_steps sum_I m_I g . v^n_I dt`.
    pub gravity: f64,
    /// Work dissipated by the artificial bulk viscosity, `sum_steps sum_L V_L q_L (-tr D_L)
    /// dt` ([`crate::viscosity::BulkViscosity`]); zero when it is off.
    pub viscous: f64,
    /// Work done against the variationally consistent correction of the test gradients,
    /// `sum_steps sum_L V_L sigma_L : (sum_I v_I (x) (B^_I - B_I)(x_L)) dt` with the
    /// mid-step stress: the corrected force is no longer the gradient of the stored and
    /// dissipated energy, and this is what it takes from (or, negative, gives to) the
    /// kinetic energy beyond them. Not part of `total`, so that a VC scheme's balance shows
    /// it; `total + vc_correction` is what such a scheme conserves. Zero for the other
    /// schemes.
    pub vc_correction: f64,
    /// `kinetic + elastic + plastic + stabilisation + wall + contact + gravity + viscous`:
    /// constant for a conservative discretisation.
    pub total: f64,
}

impl Energies {
    /// Every energy with its name, in the order of `history.csv` and the Rerun series, with
    /// `internal = elastic + plastic` after `plastic`. Taken apart field by field, so that
    /// an energy added to the struct does not compile until it is named here.
    pub fn named(&self) -> [(&'static str, f64); 11] {
        let Self {
            kinetic,
            elastic,
            plastic,
            stabilisation,
            wall,
            contact,
            gravity,
            viscous,
            vc_correction,
            total,
        } = *self;
        [
            ("kinetic", kinetic),
            ("elastic", elastic),
            ("plastic", plastic),
            ("internal", elastic + plastic),
            ("stabilisation", stabilisation),
            ("wall", wall),
            ("contact", contact),
            ("gravity", gravity),
            ("viscous", viscous),
            ("vc_correction", vc_correction),
            ("total", total),
        ]
    }
}

impl Simulation {
    /// The energies at `t^n`, each computed on its own, over this rank's owned nodes and its
    /// ledger (of a run spread over ranks, [`Simulation::assembled`] holds them all).
    pub fn energies(&self) -> Energies {
        let p = &self.particles;
        let bodies = &self.bodies;
        let domain = &self.domain;
        let [kinetic, elastic, plastic] = domain.owned_sums(p.len(), |i| {
            let v = p.full_step_velocity(i);
            let material = &bodies[p.body[i] as usize].material;
            [
                0.5 * p.mass[i] * v.length_squared(),
                material.stored_energy(
                    &p.stress[i],
                    &p.material_state[i],
                    p.volume[i],
                    p.plastic_work[i],
                ),
                p.plastic_work[i],
            ]
        });
        let work = &self.stabilisation.work;
        let [stabilisation] = domain.owned_sums(work.len(), |i| [work[i]]);
        let EnergyLedger {
            wall,
            contact,
            gravity,
            vc_correction,
            viscous,
        } = self.ledger;
        Energies {
            kinetic,
            elastic,
            plastic,
            stabilisation,
            wall,
            contact,
            gravity,
            viscous,
            vc_correction,
            total: kinetic + elastic + plastic + stabilisation + wall + contact + gravity + viscous,
        }
    }
}
