//! The signal lists of a run: what the scenario writes, and what is recorded.
//!
//! Every component declares its own measurements and energy meters (in its model's module) and
//! every controller its commands; this module holds only the scenario's signals and the
//! recording lists. Cumulative energies (`*_J`) and the fuel total are integrals of the exact
//! per-step powers — physical meters like an odometer — so the analysis can audit a run from
//! its first and last samples, whatever the recording rate; every meter is always recorded.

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
    (
        "cycle",
        "Sim_Time_s",
        "simulation time (for a controller over a link without timestamps of its own)",
    ),
];

/// Signals a hybrid adds to every recording (its audit and statistics need them).
pub const HYBRID_RECORDED: &[&str] = &[
    "Em_Work_J",
    "Em_Loss_J",
    "Battery_Soc_pct",
    "Battery_StoredEnergyOut_J",
    "Battery_Loss_J",
    "Battery_TerminalEnergy_J",
    "Battery_Throughput_J",
    "Aux_ElectricWork_J",
    "Em_Torque_Nm",
    "Battery_Power_W",
    "Hcu_Mode_1",
    "Engine_Running_bool",
    "Engine_Speed_rpm",
    "Engine_Torque_Nm",
];

/// Signals every run records besides the energy meters, whatever the user asked for: the
/// analysis needs them.
pub const ALWAYS_RECORDED: &[&str] = &[
    "Cycle_TargetSpeed_kmh",
    "Vehicle_Speed_kmh",
    "Vehicle_Distance_m",
    "Gearbox_Gear_1",
    "Engine_FuelMass_kg",
];

/// The default recording: what an engineer looks at first (those the vehicle has).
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
    "TorqueConverter_SpeedRatio_1",
    "TorqueConverter_LockupState_1",
    "Gearbox_InSpeed_radps",
    "Tcu_ShiftPhase_1",
    "DriveShaft_Torque_Nm",
    "Driver_AccelPedal_pct",
    "Driver_BrakePedal_pct",
    "Brakes_Torque_Nm",
    "Aux_Torque_Nm",
    "EngineCmd_Torque_Nm",
    "Engine_PositiveWork_J",
];
