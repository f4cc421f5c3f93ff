//! A vehicle: its parameters, the list of components they make, the controllers, and one step.
//!
//! # From a vehicle file to a plant
//! [`VehicleParams`] (the TOML file) is turned into a list of components in a fixed order —
//! engine, auxiliaries, clutch, gearbox, final drive, retarder, wheels, brakes, chassis,
//! battery, electric machine — each from its own section, each knowing its default shafts
//! (`crank`, `gearbox_in`, `gearbox_out`, `wheels`); the optional `[topology]` section moves a
//! component's port to another shaft. The generic assembler (`drivelab_core::plant`) wires
//! them: a conventional vehicle becomes three bodies (engine | clutch | gearbox input |
//! gear × axle | wheels + vehicle), the chain the fast solver takes; a hybrid's machine joins
//! the shaft of its position. This module holds no per-component physics: what each component
//! does is in its model's module.
//!
//! # Step order (invariant; ARCHITECTURE.md)
//! 1. the scenario writes the targets;
//! 2. controllers (driver → TCU → ECU → HCU), when due, read last step's measurements and write
//!    commands;
//! 3. every component's forward pass (commands in, torques, capacities, ratios out) at the
//!    start-of-step speeds;
//! 4. the drivetrain solve (integrate, speeds back);
//! 5. every component's states and meters, then its measurements, and the recorder samples.

use drivelab_controls::automatic_tcu::AutomaticTcuParams;
use drivelab_controls::driver::DriverParams;
use drivelab_controls::ecu::EcuParams;
use drivelab_controls::hcu::{Hcu, HybridParams, HybridPlantData};
use drivelab_controls::tcu::{TcuParams, Traction};
use drivelab_core::component::Component;
use drivelab_core::controller::Controller;
use drivelab_core::drivetrain::BodyId;
use drivelab_core::plant::{DynSet, Plant, Ports};
use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::units::{NewtonMeters, RadPerSec};
use drivelab_core::CoreError;
use drivelab_models::automatic_gearbox::{AutomaticGearboxComponent, AutomaticGearboxParams};
use drivelab_models::auxiliaries::{AuxiliariesComponent, AuxiliariesParams};
use drivelab_models::battery::{BatteryComponent, BatteryParams};
use drivelab_models::brakes::{BrakesComponent, BrakesParams};
use drivelab_models::chassis::{Chassis, ChassisComponent, ChassisParams};
use drivelab_models::clutch::{ClutchComponent, ClutchParams};
use drivelab_models::drive_shaft::{DriveShaftComponent, DriveShaftParams};
use drivelab_models::electric_machine::{ElectricMachineComponent, ElectricMachineParams};
use drivelab_models::engine::{EngineComponent, EngineParams, ENGINE_COMMANDS};
use drivelab_models::final_drive::{FinalDriveComponent, FinalDriveParams};
use drivelab_models::gearbox::{GearboxComponent, GearboxParams};
use drivelab_models::params::check_min;
use drivelab_models::retarder::{RetarderComponent, RetarderParams};
use drivelab_models::torque_converter::{TorqueConverterComponent, TorqueConverterParams};
use drivelab_models::wheel::{WheelParams, WheelsComponent};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use crate::signals::SCENARIO_SIGNALS;

/// Fuel properties for volumes and CO2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuelParams {
    /// Name, e.g. `diesel`.
    pub name: String,
    /// Density, kg/l.
    pub density_kg_per_l: f64,
    /// CO2 emitted per kg of fuel burnt, kg/kg.
    pub co2_kg_per_kg: f64,
    /// Lower heating value, MJ/kg (the fuel's chemical energy in the energy audit).
    #[serde(default = "diesel_lhv")]
    pub lower_heating_value_mj_per_kg: f64,
}

fn diesel_lhv() -> f64 {
    42.7
}

/// A whole vehicle as written in a vehicle file (TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Short name, used in output paths.
    pub name: String,
    /// One line for listings.
    #[serde(default)]
    pub description: String,
    pub chassis: ChassisParams,
    pub wheels: WheelParams,
    pub final_drive: FinalDriveParams,
    /// A stepped gearbox (manual or AMT) and its dry clutch …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gearbox: Option<GearboxParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clutch: Option<ClutchParams>,
    /// … or a torque converter and an automatic gearbox.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_converter: Option<TorqueConverterParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub automatic_gearbox: Option<AutomaticGearboxParams>,
    /// A compliant drive shaft between gearbox and axle, if the vehicle models one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive_shaft: Option<DriveShaftParams>,
    pub engine: EngineParams,
    pub auxiliaries: AuxiliariesParams,
    pub brakes: BrakesParams,
    /// Retarder, if the vehicle has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retarder: Option<RetarderParams>,
    /// Hybrids: the electric machine, its battery and the hybrid controller (all three or
    /// none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub electric_machine: Option<ElectricMachineParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub battery: Option<BatteryParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hybrid: Option<HybridParams>,
    pub fuel: FuelParams,
    pub driver: DriverParams,
    pub ecu: EcuParams,
    /// The shift controller of a stepped gearbox …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcu: Option<TcuParams>,
    /// … or of an automatic one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub automatic_tcu: Option<AutomaticTcuParams>,
    /// Which shaft a component's port is on, where it differs from the component's default:
    /// `[topology.electric_machine] shaft = "wheels"`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub topology: BTreeMap<String, BTreeMap<String, String>>,
}

/// The drivetrain a vehicle file describes.
#[derive(Debug, Clone, Copy)]
pub enum Transmission<'a> {
    /// Dry clutch, stepped gearbox, AMT shift controller.
    Stepped {
        clutch: &'a ClutchParams,
        gearbox: &'a GearboxParams,
        tcu: &'a TcuParams,
    },
    /// Torque converter, automatic gearbox, automatic TCU.
    Automatic {
        converter: &'a TorqueConverterParams,
        gearbox: &'a AutomaticGearboxParams,
        tcu: &'a AutomaticTcuParams,
    },
}

/// Longest vehicle name, characters.
pub const MAX_NAME_CHARS: usize = 80;

/// A vehicle's name labels its results (and, made a safe folder name, their folder): it must
/// say something, fit on a line and print as itself.
pub fn check_vehicle_name(name: &str) -> Result<(), CoreError> {
    let expected = format!(
        "a name of 1 to {MAX_NAME_CHARS} printable characters (letters, digits, '-', '_' suit a folder name best)"
    );
    let n = name.chars().count();
    if name.trim().is_empty() || n > MAX_NAME_CHARS || name.chars().any(char::is_control) {
        let shown = if n > MAX_NAME_CHARS {
            format!("{n} characters")
        } else {
            format!("{name:?}")
        };
        return Err(CoreError::param("name", shown, expected));
    }
    Ok(())
}

impl VehicleParams {
    /// Validates every component (the same checks `drivelab check` reports).
    /// Each component's own checks first (the more specific message), then what no vehicle
    /// can have ([`crate::plausibility`]).
    pub fn validate(&self) -> Result<(), CoreError> {
        Vehicle::build(self)?;
        crate::plausibility::check(self)
    }

    /// Which transmission the file describes; refuses a mix or a missing section.
    pub fn transmission(&self) -> Result<Transmission<'_>, CoreError> {
        match (
            (&self.clutch, &self.gearbox, &self.tcu),
            (
                &self.torque_converter,
                &self.automatic_gearbox,
                &self.automatic_tcu,
            ),
        ) {
            ((Some(clutch), Some(gearbox), Some(tcu)), (None, None, None)) => {
                Ok(Transmission::Stepped {
                    clutch,
                    gearbox,
                    tcu,
                })
            }
            ((None, None, None), (Some(converter), Some(gearbox), Some(tcu))) => {
                Ok(Transmission::Automatic {
                    converter,
                    gearbox,
                    tcu,
                })
            }
            _ => {
                let have = |b: bool| if b { "given" } else { "missing" };
                Err(CoreError::param(
                    "transmission",
                    format!(
                        "clutch {}, gearbox {}, tcu {}; torque_converter {}, automatic_gearbox {}, automatic_tcu {}",
                        have(self.clutch.is_some()),
                        have(self.gearbox.is_some()),
                        have(self.tcu.is_some()),
                        have(self.torque_converter.is_some()),
                        have(self.automatic_gearbox.is_some()),
                        have(self.automatic_tcu.is_some()),
                    ),
                    "[clutch], [gearbox] and [tcu] (a stepped gearbox), or [torque_converter], [automatic_gearbox] and [automatic_tcu] (an automatic)",
                ))
            }
        }
    }

    /// Every forward gear's ratio (input / output speed), 1st first.
    pub fn gear_ratios(&self) -> Result<Vec<f64>, CoreError> {
        Ok(match self.transmission()? {
            Transmission::Stepped { gearbox, .. } => gearbox.ratios.clone(),
            Transmission::Automatic { gearbox, .. } => gearbox.build()?.ratios().to_vec(),
        })
    }

    /// What a shift controller's traction checks know of this vehicle: the engine's full
    /// load and the vehicle's mass with its payload.
    pub fn traction(&self) -> Result<Traction, CoreError> {
        Ok(Traction {
            full_load: self.engine.full_load.build("engine.full_load")?,
            mass_kg: self.chassis.mass_kg + self.chassis.payload_kg,
        })
    }

    /// The gear a start from rest uses.
    pub fn start_gear(&self) -> usize {
        match self.transmission() {
            Ok(Transmission::Stepped { tcu, .. }) => tcu.start_gear,
            Ok(Transmission::Automatic { tcu, .. }) => tcu.start_gear,
            Err(_) => 1,
        }
    }

    /// The same vehicle without its hybrid system: no machine, battery or hybrid controller,
    /// and the electric auxiliaries driven by the engine at the same power — the conventional
    /// baseline a hybrid's fuel saving is measured against. A conventional vehicle is returned
    /// as it is.
    pub fn without_hybrid(&self) -> VehicleParams {
        let mut p = self.clone();
        if p.electric_machine.is_some() || p.battery.is_some() || p.hybrid.is_some() {
            p.electric_machine = None;
            p.battery = None;
            p.hybrid = None;
            p.auxiliaries.power_w += p.auxiliaries.electric_power_w;
            p.auxiliaries.electric_power_w = 0.0;
            p.name = format!("{}-conventional", p.name);
            p.description = format!("{} without its hybrid system", p.description);
        }
        p
    }
}

/// Commands a hybrid plant reads instead of the ECU's and TCU's (the HCU writes them): engine
/// torque, ignition, exhaust brake; clutch; brakes.
const HYBRID_ENGINE: [&str; 3] = [
    "HcuCmd_EngineTorque_Nm",
    "HcuCmd_Ignition_bool",
    "EngineCmd_ExhaustBrake_bool",
];

/// Ids of the scenario's signals.
#[derive(Debug, Clone, Copy)]
pub struct ScenarioIds {
    pub target_speed: SignalId,
    pub target_speed_kmh: SignalId,
    pub target_accel: SignalId,
    pub grade: SignalId,
    pub time: SignalId,
}

/// An assembled vehicle: its plant, controllers and the bus.
#[derive(Clone)]
pub struct Vehicle {
    pub params: VehicleParams,
    pub registry: Registry,
    pub bus: Bus,
    controllers: Vec<Box<dyn Controller>>,
    /// Per controller: (run every n model steps, model step of its next run).
    schedule: Vec<(u64, u64)>,
    /// Model steps seen by `control`, and the earliest next run of any controller.
    control_clock: (u64, u64),
    plant: Plants,
    scenario: ScenarioIds,
    speed_id: SignalId,
    distance_id: SignalId,
    soc_id: Option<SignalId>,
    wheel_body: BodyId,
}

impl std::fmt::Debug for Vehicle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Vehicle")
            .field("name", &self.params.name)
            .finish_non_exhaustive()
    }
}

/// The components of a vehicle with a stepped gearbox (conventional or parallel hybrid), in
/// step order.
type AmtSet = (
    Option<EngineComponent>,
    Option<AuxiliariesComponent>,
    Option<ClutchComponent>,
    Option<GearboxComponent>,
    Option<FinalDriveComponent>,
    Option<RetarderComponent>,
    Option<WheelsComponent>,
    Option<BrakesComponent>,
    Option<ChassisComponent>,
    Option<BatteryComponent>,
    Option<ElectricMachineComponent>,
);

/// The components of a vehicle with a torque converter and an automatic gearbox.
type AtSet = (
    Option<EngineComponent>,
    Option<AuxiliariesComponent>,
    Option<TorqueConverterComponent>,
    Option<AutomaticGearboxComponent>,
    Option<DriveShaftComponent>,
    Option<FinalDriveComponent>,
    Option<RetarderComponent>,
    Option<WheelsComponent>,
    Option<BrakesComponent>,
    Option<ChassisComponent>,
);

/// The assembled plant: a vehicle of a kind known at compile time gets its components as a
/// typed tuple (static calls, the fast path); any other, and a check of the fast path, as a
/// list.
#[derive(Clone)]
enum Plants {
    Amt(Box<Plant<AmtSet>>),
    At(Box<Plant<AtSet>>),
    Any(Box<Plant<DynSet>>),
}

/// Runs `$body` with `$p` bound to the plant, whichever kind it is.
macro_rules! plant {
    ($self:expr, $p:ident => $body:expr) => {
        match $self {
            Plants::Amt($p) => $body,
            Plants::At($p) => $body,
            Plants::Any($p) => $body,
        }
    };
}

/// A vehicle's components in step order, typed by the kind of transmission (built once per
/// vehicle: the variants' sizes do not matter).
#[allow(clippy::large_enum_variant)]
enum Components {
    Amt(AmtSet),
    At(AtSet),
}

/// The hybrid controller of a vehicle with `[electric_machine]`, `[battery]` and `[hybrid]`
/// (`None` without them), built on what it needs to know of the powertrain.
pub fn hybrid_controller(p: &VehicleParams) -> Result<Option<Hcu>, CoreError> {
    let (Some(m), Some(b), Some(h)) = (&p.electric_machine, &p.battery, &p.hybrid) else {
        return Ok(None);
    };
    let battery = b.build()?;
    let data = HybridPlantData {
        engine: p.engine.build()?,
        machine: m.build()?,
        gear_ratios: p.gear_ratios()?,
        final_drive_ratio: p.final_drive.build()?.ratio,
        fuel_lhv_j_per_kg: p.fuel.lower_heating_value_mj_per_kg * 1e6,
        idle_rpm: p.ecu.idle_speed_rpm,
        battery_voltage_v: battery.open_circuit().0,
        battery_resistance_ohm: battery.resistance(0.0),
    };
    Ok(Some(h.build(&p.ecu, data)?))
}

/// The components of a vehicle file, in step order, and whether it is a hybrid.
fn components(p: &VehicleParams) -> Result<(Components, bool), CoreError> {
    let hybrid = match (&p.electric_machine, &p.battery, &p.hybrid) {
        (None, None, None) => false,
        (Some(_), Some(_), Some(_)) => true,
        _ => {
            let have = |b: bool| if b { "given" } else { "missing" };
            return Err(CoreError::param(
                "electric_machine / battery / hybrid",
                format!(
                    "electric_machine {}, battery {}, hybrid {}",
                    have(p.electric_machine.is_some()),
                    have(p.battery.is_some()),
                    have(p.hybrid.is_some())
                ),
                "all three sections for a hybrid, or none",
            ));
        }
    };
    if !hybrid && p.auxiliaries.electric_power_w > 0.0 {
        return Err(CoreError::param(
            "auxiliaries.electric_power_w",
            p.auxiliaries.electric_power_w,
            "0 on a vehicle without a [battery] (no electric bus to draw from)",
        ));
    }
    let transmission = p.transmission()?;
    let engine = p.engine.build()?;
    let aux = p.auxiliaries.build()?;
    let idle_load = aux.torque(engine.idle_speed).0;
    let (engine_cmd, clutch_cmd, brake_cmd) = if hybrid {
        (
            HYBRID_ENGINE,
            "HcuCmd_ClutchEngage_pct",
            "HcuCmd_BrakeTorque_Nm",
        )
    } else {
        (
            ENGINE_COMMANDS,
            "ClutchCmd_Engage_pct",
            "BrakesCmd_Torque_Nm",
        )
    };
    let wheel = p.wheels.build()?;
    let retarder = match &p.retarder {
        Some(r) => Some(RetarderComponent::new(r.build()?, brake_cmd)),
        None => None,
    };
    let engine = Some(EngineComponent::new(engine, engine_cmd, idle_load, hybrid));
    let aux = Some(AuxiliariesComponent::new(
        aux,
        p.auxiliaries.electric_power_w,
    ));
    let final_drive = Some(FinalDriveComponent::new(p.final_drive.build()?));
    let wheels = Some(WheelsComponent::new(wheel));
    let brakes = Some(BrakesComponent::new(p.brakes.build()?, brake_cmd));
    let chassis = Some(ChassisComponent::new(p.chassis.build()?, wheel.radius_m));
    let drive_shaft = match &p.drive_shaft {
        Some(d) => Some(d.build()?),
        None => None,
    };
    let set = match transmission {
        Transmission::Stepped {
            clutch,
            gearbox,
            tcu,
        } => {
            if drive_shaft.is_some() {
                return Err(CoreError::param(
                    "drive_shaft",
                    "given with a stepped gearbox",
                    "a [drive_shaft] only with an automatic gearbox (the AMT chain is rigid)",
                ));
            }
            let (battery, machine) = match (&p.electric_machine, &p.battery) {
                (Some(m), Some(b)) => (
                    Some(BatteryComponent::new(b.build()?)),
                    Some(ElectricMachineComponent::new(m.build()?)),
                ),
                _ => (None, None),
            };
            Components::Amt((
                engine,
                aux,
                Some(ClutchComponent::new(clutch.build()?, clutch_cmd)),
                Some(GearboxComponent::new(gearbox.build()?, tcu.start_gear)),
                final_drive,
                retarder,
                wheels,
                brakes,
                chassis,
                battery,
                machine,
            ))
        }
        Transmission::Automatic {
            converter,
            gearbox,
            tcu,
        } => {
            if hybrid {
                return Err(CoreError::param(
                    "electric_machine",
                    "given with an automatic gearbox",
                    "a hybrid with a dry clutch and a stepped gearbox (the hybrid controller works the clutch)",
                ));
            }
            Components::At((
                engine,
                aux,
                Some(TorqueConverterComponent::new(converter.build()?)),
                Some(AutomaticGearboxComponent::new(
                    gearbox.build()?,
                    tcu.start_gear,
                )),
                drive_shaft,
                final_drive,
                retarder,
                wheels,
                brakes,
                chassis,
            ))
        }
    };
    Ok((set, hybrid))
}

/// Moves the `Some` components of a typed set into a list (the general assembler's path).
macro_rules! boxed {
    ($set:expr; $($i:tt),+) => {{
        fn push<T: Component + Clone + 'static>(v: &mut Vec<Box<dyn Component>>, c: Option<T>) {
            if let Some(c) = c {
                v.push(Box::new(c));
            }
        }
        let set = $set;
        let mut v: Vec<Box<dyn Component>> = Vec::new();
        $(push(&mut v, set.$i);)+
        v
    }};
}

impl Components {
    /// The same components as a list.
    fn boxed(self) -> Vec<Box<dyn Component>> {
        match self {
            Components::Amt(s) => boxed!(s; 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10),
            Components::At(s) => boxed!(s; 0, 1, 2, 3, 4, 5, 6, 7, 8, 9),
        }
    }
}

/// How a vehicle is assembled (the defaults are what a run uses; the others cross-check).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Assembly {
    /// Solve even a three-body chain with the general drivetrain solver.
    pub general_solver: bool,
    /// Step the components through the boxed list even where a typed set exists.
    pub dynamic_components: bool,
}

impl Vehicle {
    /// Validates the parameters and assembles the vehicle, at rest with the engine idling.
    pub fn build(p: &VehicleParams) -> Result<Self, CoreError> {
        Self::build_with(p, Assembly::default())
    }

    /// As [`Vehicle::build`], assembled as `how` says (the fast paths' cross-checks).
    pub fn build_with(p: &VehicleParams, how: Assembly) -> Result<Self, CoreError> {
        check_vehicle_name(&p.name)?;
        check_min("fuel.density_kg_per_l", p.fuel.density_kg_per_l, 0.0, false)?;
        check_min("fuel.co2_kg_per_kg", p.fuel.co2_kg_per_kg, 0.0, true)?;
        check_min(
            "fuel.lower_heating_value_mj_per_kg",
            p.fuel.lower_heating_value_mj_per_kg,
            0.0,
            false,
        )?;
        let (comps, hybrid) = components(p)?;
        let ratios = p.gear_ratios()?;
        let shift: Box<dyn Controller> = match p.transmission()? {
            Transmission::Stepped { tcu, .. } => {
                Box::new(tcu.build(&ratios, p.ecu.idle_speed_rpm, p.traction()?)?)
            }
            Transmission::Automatic { gearbox, tcu, .. } => {
                let gb = gearbox.build()?;
                Box::new(tcu.build(gb.ratios(), gb.shift_table(), gb.element_count())?)
            }
        };
        let mut controllers: Vec<Box<dyn Controller>> =
            vec![Box::new(p.driver.build()?), shift, Box::new(p.ecu.build()?)];
        if let Some(rows) = &p.driver.accel_limits {
            crate::mission::AccelLimits::from_rows("driver.accel_limits", rows)?;
        }
        if hybrid {
            if let Some(hcu) = hybrid_controller(p)? {
                controllers.push(Box::new(hcu));
            }
        }
        let ports: Ports = p
            .topology
            .iter()
            .flat_map(|(c, m)| {
                m.iter()
                    .map(move |(port, shaft)| (c.clone(), port.clone(), shaft.clone()))
            })
            .collect();
        let mut ports = ports;
        // A drive shaft ends on its own shaft, `axle_in`, which the final drive then takes
        // as its input (unless the topology says otherwise).
        if p.drive_shaft.is_some()
            && !p
                .topology
                .get("final_drive")
                .is_some_and(|m| m.contains_key("input"))
        {
            ports.push((
                "final_drive".to_string(),
                "input".to_string(),
                "axle_in".to_string(),
            ));
        }
        let mut registry = Registry::new();
        let general = how.general_solver;
        let mut plant = match (comps, how.dynamic_components) {
            (c, true) => Plants::Any(Box::new(Plant::assemble(
                DynSet::new(c.boxed()),
                &ports,
                &mut registry,
                general,
            )?)),
            (Components::Amt(c), false) => Plants::Amt(Box::new(Plant::assemble(
                c,
                &ports,
                &mut registry,
                general,
            )?)),
            (Components::At(c), false) => Plants::At(Box::new(Plant::assemble(
                c,
                &ports,
                &mut registry,
                general,
            )?)),
        };
        let mut sc = [SignalId(0); SCENARIO_SIGNALS.len()];
        for (i, (w, n, d)) in SCENARIO_SIGNALS.iter().enumerate() {
            sc[i] = registry.register(n, w, d)?;
        }
        let scenario = ScenarioIds {
            target_speed: sc[0],
            target_speed_kmh: sc[1],
            target_accel: sc[2],
            grade: sc[3],
            time: sc[4],
        };
        for c in &controllers {
            for (name, doc) in c.writes() {
                registry.register(name, c.name(), doc)?;
            }
        }
        plant!(&mut plant, p => p.connect(&registry))?;
        for c in &mut controllers {
            c.connect(&registry)?;
        }
        let mut bus = Bus::new(&registry);
        let ignition = registry.lookup(if hybrid {
            HYBRID_ENGINE[1]
        } else {
            ENGINE_COMMANDS[1]
        })?;
        bus.set(ignition, 1.0);
        plant!(&mut plant, p => {
            p.init(&mut bus);
            p.publish(&mut bus)
        });
        let wheel_body = plant!(&plant, p => p.shaft("wheels"))
            .map(|(b, _)| b)
            .ok_or_else(|| {
                CoreError::param("topology", "no `wheels` shaft", "a vehicle with wheels")
            })?;
        Ok(Self {
            params: p.clone(),
            speed_id: registry.lookup("Vehicle_Speed_mps")?,
            distance_id: registry.lookup("Vehicle_Distance_m")?,
            soc_id: registry.find("Battery_Soc_pct"),
            registry,
            bus,
            schedule: vec![(1, 0); controllers.len()],
            control_clock: (0, 0),
            controllers,
            plant,
            scenario,
            wheel_body,
        })
    }

    /// Whether the vehicle is a hybrid (has a machine and a battery).
    pub fn is_hybrid(&self) -> bool {
        self.soc_id.is_some()
    }

    /// Battery state of charge, % (hybrids).
    pub fn soc_pct(&self) -> Option<f64> {
        self.soc_id.map(|id| self.bus.get(id))
    }

    /// Id of `Vehicle_Speed_mps`.
    pub fn speed_id(&self) -> SignalId {
        self.speed_id
    }
    /// Id of `Vehicle_Distance_m`.
    pub fn distance_id(&self) -> SignalId {
        self.distance_id
    }

    /// The ids of the scenario's signals.
    pub fn scenario_ids(&self) -> &ScenarioIds {
        &self.scenario
    }

    /// The drivetrain (bodies, couplings, speeds).
    pub fn drivetrain(&self) -> &drivelab_core::drivetrain::Drivetrain {
        plant!(&self.plant, p => p.drivetrain())
    }

    /// Forward gears of the gearbox.
    pub fn gears(&mut self) -> usize {
        plant!(&mut self.plant, p => p.gears())
    }

    /// Sets the model step: each controller then runs every `round(period/h)` steps (≥ 1).
    pub fn set_step(&mut self, h: f64) {
        plant!(&mut self.plant, p => p.set_step(h));
        for (c, s) in self.controllers.iter().zip(self.schedule.iter_mut()) {
            let n = (c.period_s() / h).round().clamp(1.0, u32::MAX as f64) as u64;
            *s = (n, 0);
        }
        self.control_clock = (0, 0);
    }

    /// Runs the controllers due in the step starting at `t` (model step `h`).
    #[inline]
    pub fn control(&mut self, t: f64, h: f64) {
        let (k, next) = self.control_clock;
        self.control_clock.0 = k + 1;
        if k < next {
            return;
        }
        let mut earliest = u64::MAX;
        for (c, s) in self.controllers.iter_mut().zip(self.schedule.iter_mut()) {
            if s.1 == k {
                c.step(&mut self.bus, t, h * s.0 as f64);
                s.1 = k + s.0;
            }
            earliest = earliest.min(s.1);
        }
        self.control_clock.1 = earliest;
    }

    /// Advances the plant by one step `h` (it reads the road grade from the bus).
    #[inline]
    pub fn plant_step(&mut self, h: f64) {
        let bus = &mut self.bus;
        plant!(&mut self.plant, p => p.step(bus, h));
    }

    /// Puts the vehicle in gear `g` with the clutch closed at speed `v` m/s (for tests and
    /// steady-state scenarios); every body turns at the matching speed.
    pub fn set_rolling(&mut self, g: usize, v: f64) {
        let bus = &mut self.bus;
        plant!(&mut self.plant, p => p.rolling(g, v, bus));
    }

    /// Auxiliary load torque at engine speed `w`.
    pub fn aux_torque(&self, w: RadPerSec) -> NewtonMeters {
        self.params
            .auxiliaries
            .build()
            .map(|a| a.torque(w))
            .unwrap_or(NewtonMeters(0.0))
    }

    /// Wheel radius, m.
    pub fn wheel_radius(&self) -> f64 {
        self.params.wheels.radius_m
    }
    /// Final drive ratio.
    pub fn final_drive_ratio(&self) -> f64 {
        self.params.final_drive.ratio
    }
    /// Final drive efficiency.
    pub fn final_drive_efficiency(&self) -> f64 {
        self.params.final_drive.efficiency
    }
    /// The runtime chassis.
    pub fn chassis(&self) -> Chassis {
        self.params
            .chassis
            .build()
            .expect("validated when the vehicle was built")
    }
    /// Total inertia of the wheel body (wheels, the vehicle's mass as `m·r²`, and what is
    /// lumped onto them), kg·m².
    pub fn wheel_body_inertia(&self) -> f64 {
        self.drivetrain().inertia(self.wheel_body)
    }
}
