//! The plant's signals: every measurement the models publish, with its one writer.
//!
//! Controllers declare their own command signals (`drivelab_controls`); this table is the
//! plant side. Cumulative energies (`*_J`) and the fuel total are integrals of the exact
//! per-step powers — physical meters like an odometer — so the analysis can audit a run from
//! its first and last samples, whatever the recording rate.

use drivelab_core::signal::{Registry, SignalId};
use drivelab_core::CoreError;

macro_rules! plant_signals {
    ($( $field:ident : $writer:literal, $name:literal, $doc:literal; )*) => {
        /// Ids of the plant's signals.
        #[derive(Debug, Clone, Copy)]
        pub struct PlantIds { $( pub $field: SignalId, )* }

        /// Slot of each plant signal in the bus (the plant registers first, so slot = id).
        #[allow(non_camel_case_types)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(usize)]
        pub enum Slot { $( $field, )* }

        /// (writer, name, help) of every plant signal.
        pub const PLANT_SIGNALS: &[(&str, &str, &str)] = &[ $( ($writer, $name, $doc), )* ];

        /// Number of plant signals.
        pub const N_PLANT: usize = PLANT_SIGNALS.len();

        impl PlantIds {
            /// Registers every plant signal, first in an empty registry, so that they occupy
            /// the contiguous slots `0..N_PLANT` (in [`Slot`] order) and publish as one block.
            pub fn register(r: &mut Registry) -> Result<Self, CoreError> {
                if !r.is_empty() {
                    return Err(CoreError::SignalName { name: "plant".into(), problem: "plant signals must be registered first".into() });
                }
                Ok(Self { $( $field: r.register($name, $writer, $doc)?, )* })
            }
        }
    };
}

/// Signals the scenario writes (targets and road), registered after the plant's.
pub const SCENARIO_SIGNALS: &[(&str, &str, &str)] = &[
    (
        "cycle",
        "Cycle_TargetSpeed_mps",
        "target speed of the drive cycle",
    ),
    (
        "cycle",
        "Cycle_TargetSpeed_kmh",
        "target speed of the drive cycle",
    ),
    (
        "cycle",
        "Cycle_TargetAccel_mps2",
        "slope of the target trace over the preview time",
    ),
    ("cycle", "Road_Grade_pct", "road grade (positive uphill)"),
];

plant_signals! {
    engine_speed: "engine", "Engine_Speed_radps", "crankshaft speed";
    engine_rpm: "engine", "Engine_Speed_rpm", "crankshaft speed";
    engine_torque: "engine", "Engine_Torque_Nm", "net torque at the flywheel";
    engine_indicated: "engine", "Engine_IndicatedTorque_Nm", "torque the fuel delivers above motoring";
    engine_max_torque: "engine", "Engine_MaxTorque_Nm", "full-load torque at the current speed";
    fuel_rate: "engine", "Engine_FuelRate_gps", "fuel mass flow";
    fuel_mass: "engine", "Engine_FuelMass_kg", "fuel used since the start";
    engine_temp: "engine", "Engine_Temp_K", "engine temperature (warm-up model)";
    engine_running: "engine", "Engine_Running_bool", "engine firing";
    engine_pos_work: "engine", "Engine_PositiveWork_J", "positive work at the flywheel since the start";
    engine_neg_work: "engine", "Engine_NegativeWork_J", "work absorbed by engine friction and exhaust brake";
    aux_torque: "auxiliaries", "Aux_Torque_Nm", "auxiliary load torque on the crankshaft";
    aux_work: "auxiliaries", "Aux_Work_J", "energy taken by the auxiliaries";
    clutch_torque: "clutch", "Clutch_Torque_Nm", "torque through the clutch";
    clutch_slip: "clutch", "Clutch_SlipSpeed_radps", "engine speed minus gearbox input speed";
    clutch_state: "clutch", "Clutch_State_1", "0 open, 1 slipping, 2 locked";
    clutch_capacity: "clutch", "Clutch_Capacity_Nm", "kinetic torque capacity";
    clutch_loss: "clutch", "Clutch_Loss_J", "energy dissipated by clutch slip";
    gear: "gearbox", "Gearbox_Gear_1", "engaged gear (0 = neutral)";
    gb_in_speed: "gearbox", "Gearbox_InSpeed_radps", "gearbox input shaft speed";
    gb_out_speed: "gearbox", "Gearbox_OutSpeed_radps", "gearbox output (propeller shaft) speed";
    gb_out_torque: "gearbox", "Gearbox_OutTorque_Nm", "torque out of the gearbox";
    gb_loss: "gearbox", "Gearbox_Loss_J", "gear mesh and synchroniser losses";
    fd_loss: "final_drive", "FinalDrive_Loss_J", "axle losses";
    retarder_torque: "retarder", "Retarder_Torque_Nm", "retarder drag and braking torque at the wheels";
    retarder_loss: "retarder", "Retarder_Loss_J", "energy taken by the retarder (idle losses and braking)";
    wheel_speed: "wheels", "Wheel_Speed_radps", "wheel speed";
    brake_torque: "brakes", "Brakes_Torque_Nm", "service brake friction torque acting";
    brake_work: "brakes", "Brakes_Work_J", "energy dissipated by the service brakes";
    speed: "chassis", "Vehicle_Speed_mps", "vehicle speed";
    speed_kmh: "chassis", "Vehicle_Speed_kmh", "vehicle speed";
    accel: "chassis", "Vehicle_Accel_mps2", "vehicle acceleration over the last step";
    distance: "chassis", "Vehicle_Distance_m", "distance driven";
    aero_force: "chassis", "Chassis_AeroForce_N", "aerodynamic drag";
    aero_work: "chassis", "Chassis_AeroWork_J", "energy into aerodynamic drag";
    rolling_work: "chassis", "Chassis_RollingWork_J", "energy into rolling resistance";
    grade_work: "chassis", "Chassis_GradeWork_J", "energy into potential energy (climbing)";
    kinetic: "chassis", "Driveline_KineticEnergy_J", "kinetic energy of vehicle and rotating parts";
}

/// Commands the plant reads (written by controllers).
pub const PLANT_READS: &[&str] = &[
    "EngineCmd_Torque_Nm",
    "EngineCmd_Ignition_bool",
    "EngineCmd_ExhaustBrake_bool",
    "ClutchCmd_Engage_pct",
    "GearboxCmd_Gear_1",
    "BrakesCmd_Torque_Nm",
];

/// Signals every run records, whatever the user asked for: the analysis needs them.
pub const ALWAYS_RECORDED: &[&str] = &[
    "Cycle_TargetSpeed_kmh",
    "Vehicle_Speed_kmh",
    "Vehicle_Distance_m",
    "Gearbox_Gear_1",
    "Engine_FuelMass_kg",
    "Engine_PositiveWork_J",
    "Engine_NegativeWork_J",
    "Aux_Work_J",
    "Clutch_Loss_J",
    "Gearbox_Loss_J",
    "FinalDrive_Loss_J",
    "Retarder_Loss_J",
    "Brakes_Work_J",
    "Chassis_AeroWork_J",
    "Chassis_RollingWork_J",
    "Chassis_GradeWork_J",
    "Driveline_KineticEnergy_J",
];

/// The default recording: what an engineer looks at first.
pub const DEFAULT_RECORDED: &[&str] = &[
    "Cycle_TargetSpeed_kmh",
    "Vehicle_Speed_kmh",
    "Vehicle_Accel_mps2",
    "Vehicle_Distance_m",
    "Road_Grade_pct",
    "Engine_Speed_rpm",
    "Engine_Torque_Nm",
    "Engine_FuelRate_gps",
    "Engine_FuelMass_kg",
    "Engine_Temp_K",
    "Gearbox_Gear_1",
    "Clutch_State_1",
    "Clutch_SlipSpeed_radps",
    "Clutch_Torque_Nm",
    "Driver_AccelPedal_pct",
    "Driver_BrakePedal_pct",
    "Brakes_Torque_Nm",
    "Aux_Torque_Nm",
    "EngineCmd_Torque_Nm",
    "Engine_PositiveWork_J",
];
