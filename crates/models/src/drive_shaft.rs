//! Compliant drive shaft with backlash (seed 001 eq. 3, seed 002 eq. 9's slack).
//!
//! `T = k·(Δθ ∓ b/2) + c·Δω` outside the free play `b` (total, both directions; no torque
//! inside it), with `Δθ = θ_in − θ_out` the twist between the gearbox output and the axle
//! input, a state of its own. The drivetrain solver evaluates it at mid-step (implicit
//! midpoint: unconditionally stable, the spring's energy conserved exactly), so a tip-in
//! rings the driveline at its shuffle frequency `√(k·(J₁+J₂)/(J₁·J₂))/2π` and the damper
//! takes the oscillation out at the rate `c` sets.
//!
//! Meters: the damper's dissipation (**loss**) and the energy held in the twist (**storage**:
//! what the shaft took from the bodies less what its damper dissipated — the spring's energy,
//! exactly while the shaft stays in contact).

use drivelab_core::component::{Component, Role, ShaftId, SpringId};
use drivelab_core::plant::{write_block, After, Attach, Publish, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_inertia, check_min};

/// Drive shaft parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveShaftParams {
    /// Torsional stiffness, N·m/rad (at the shaft, gearbox-output side).
    pub stiffness_nm_per_rad: f64,
    /// Torsional damping, N·m·s/rad.
    #[serde(default)]
    pub damping_nms_per_rad: f64,
    /// Free play, rad (total: the shaft turns this far before it carries torque again after
    /// a torque reversal).
    #[serde(default)]
    pub backlash_rad: f64,
    /// Inertia on the axle side (propeller shaft and pinion), kg·m².
    pub output_inertia_kgm2: f64,
}

/// The drive shaft on a vehicle: a compliant shaft from its `input` shaft (the gearbox
/// output) to its `output` (the axle input), the propeller shaft's inertia on the output.
#[derive(Debug, Clone)]
pub struct DriveShaftComponent {
    p: DriveShaftParams,
    spring: SpringId,
    first: SignalId,
    torque: f64,
    twist: f64,
    loss: f64,
    stored: f64,
}

impl DriveShaftParams {
    /// Validates into a component.
    pub fn build(&self) -> Result<DriveShaftComponent, CoreError> {
        check_min(
            "drive_shaft.stiffness_nm_per_rad",
            self.stiffness_nm_per_rad,
            0.0,
            false,
        )?;
        check_min(
            "drive_shaft.damping_nms_per_rad",
            self.damping_nms_per_rad,
            0.0,
            true,
        )?;
        check_min("drive_shaft.backlash_rad", self.backlash_rad, 0.0, true)?;
        check_inertia(
            "drive_shaft.output_inertia_kgm2",
            self.output_inertia_kgm2,
            false,
        )?;
        Ok(DriveShaftComponent {
            p: self.clone(),
            spring: SpringId::default(),
            first: SignalId(0),
            torque: 0.0,
            twist: 0.0,
            loss: 0.0,
            stored: 0.0,
        })
    }
}

impl DriveShaftComponent {
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        write_block(
            p,
            self.first,
            [self.torque, self.twist, self.loss, self.stored],
        );
    }
}

impl Component for DriveShaftComponent {
    fn name(&self) -> &'static str {
        "drive_shaft"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        let input: ShaftId = a.shaft("input", "gearbox_out");
        let output = a.shaft("output", "axle_in");
        a.inertia(output, self.p.output_inertia_kgm2);
        self.spring = a.spring(
            input,
            output,
            self.p.stiffness_nm_per_rad,
            self.p.damping_nms_per_rad,
            self.p.backlash_rad,
        );
        self.first = a.signal("DriveShaft_Torque_Nm", "torque through the drive shaft")?;
        a.signal("DriveShaft_Twist_rad", "twist of the drive shaft")?;
        a.meter(
            "DriveShaft_Loss_J",
            "energy the drive shaft's damping dissipated",
            Role::Loss,
            "drive_shaft",
            "driveline",
        )?;
        a.meter(
            "DriveShaft_StoredEnergy_J",
            "energy held in the drive shaft's twist",
            Role::Storage,
            "drive_shaft_twist",
            "storage",
        )?;
        Ok(())
    }
    fn has_forward(&self) -> bool {
        false
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let (t, work, damping, twist) = s.spring(self.spring);
        self.torque = t;
        self.twist = twist;
        self.loss += damping;
        self.stored += work - damping;
        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}
