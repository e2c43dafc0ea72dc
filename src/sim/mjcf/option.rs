//! `<option>` and its `<flag>` child (MuJoCo's `mjOption`, XML reference "option"): every
//! attribute either has its effect on the model or is refused; none is silently dropped.
//!
//! | attribute | effect here |
//! |---|---|
//! | `timestep` | [`Model::timestep`](crate::sim::model::Model) |
//! | `gravity` | `Model::gravity` (zero with `<flag gravity="disable"/>`) |
//! | `density`, `viscosity`, `wind` | the fluid medium of MuJoCo's inertia-box model (`sim::fluid`) |
//! | `integrator` | `Euler` is our semi-implicit Euler step; `RK4`, `implicit`, `implicitfast` are refused by [`load_file`](super::load_file) and accepted by [`load_file_for_dynamics`](super::load_file_for_dynamics), whose users only evaluate the continuous-time dynamics |
//! | `magnetic` | none: it acts only on magnetometer sensors, which the loader skips |
//! | `impratio`, `tolerance`, `ls_tolerance`, `noslip_tolerance`, `ccd_tolerance`, `sleep_tolerance`, `cone`, `jacobian`, `solver`, `iterations`, `ls_iterations`, `noslip_iterations`, `ccd_iterations`, `sdf_iterations`, `sdf_initpoints`, `apirate` | none: settings of MuJoCo's constraint solver and collision detection; the simulator has neither (its contacts and limits are penalty forces, `docs/deviations.md`) |
//! | `o_margin`, `o_solref`, `o_solimp`, `o_friction` | none unless `<flag override="enable"/>`, which is refused |
//! | `actuatorgroupdisable` | refused when it names a group |
//!
//! `<flag>`: `gravity`, `spring`, `damper`, `limit` and `constraint` have their effect
//! (gravity 0; stiffness 0; damping 0; no joint or tendon ranges); `contact` and
//! `frictionloss`/`equality` need none (a loaded model has no contacts; friction loss and
//! equalities are refused where they appear); `actuation="disable"` and `override="enable"` are
//! refused; the rest (`clampctrl`, `warmstart`, `filterparent`, `refsafe`, `sensor`, `midphase`,
//! `eulerdamp`, `autoreset`, `nativeccd`, `multiccd`, `island`, `energy`, `fwdinv`,
//! `invdiscrete`, `sleep`, `diagexact`, `ipc`, `speculative`) concern solver, sensors or
//! bookkeeping and change nothing here.

use nalgebra::Vector3;
use roxmltree::Node;

use super::attrs::{Reader, MAIN_CLASS};
use super::error::{MjcfError, MjcfErrorKind};

/// MuJoCo's integrators (`mjtIntegrator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit Euler (MuJoCo's default), the simulator's own step.
    Euler,
    /// Fourth-order Runge–Kutta.
    Rk4,
    /// Implicit in velocity.
    Implicit,
    /// Implicit in velocity, without the Coriolis terms.
    ImplicitFast,
}

/// The physics `<option>` sets, after its `<flag>`s.
#[derive(Clone, Debug)]
pub(super) struct Options {
    pub gravity: Vector3<f64>,
    pub timestep: Option<f64>,
    pub integrator: Integrator,
    /// Where the file names an integrator other than Euler (byte offset of the value).
    pub foreign_integrator: Option<usize>,
    /// `density` (kg/m³), `viscosity` (Pa·s), `wind` (m/s, world frame).
    pub density: f64,
    pub viscosity: f64,
    pub wind: Vector3<f64>,
    /// `<flag spring="disable">`, `damper`, `limit` or `constraint`.
    pub no_springs: bool,
    pub no_dampers: bool,
    pub no_limits: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            gravity: Vector3::new(0.0, 0.0, -9.81),
            timestep: None,
            integrator: Integrator::Euler,
            foreign_integrator: None,
            density: 0.0,
            viscosity: 0.0,
            wind: Vector3::zeros(),
            no_springs: false,
            no_dampers: false,
            no_limits: false,
        }
    }
}

/// Attributes of `<option>` that act only on MuJoCo's constraint solver, collision detection,
/// magnetometers or the overridden contact parameters (module table).
const NO_EFFECT: &[&str] = &[
    "impratio",
    "tolerance",
    "ls_tolerance",
    "noslip_tolerance",
    "ccd_tolerance",
    "sleep_tolerance",
    "cone",
    "jacobian",
    "solver",
    "iterations",
    "ls_iterations",
    "noslip_iterations",
    "ccd_iterations",
    "sdf_iterations",
    "sdf_initpoints",
    "apirate",
    "magnetic",
    "o_margin",
    "o_solref",
    "o_solimp",
    "o_friction",
    "collision",
    "mpr_iterations",
    "mpr_tolerance",
];

/// `<flag>` attributes that change nothing in a loaded model (module docs).
const FLAGS_NO_EFFECT: &[&str] = &[
    "contact",
    "frictionloss",
    "equality",
    "clampctrl",
    "warmstart",
    "filterparent",
    "refsafe",
    "sensor",
    "midphase",
    "eulerdamp",
    "autoreset",
    "nativeccd",
    "multiccd",
    "island",
    "energy",
    "fwdinv",
    "invdiscrete",
    "sleep",
    "diagexact",
    "ipc",
    "speculative",
];

fn unknown(reader: &Reader, node: Node, attribute: &str, element: &str) -> MjcfError {
    let at = node
        .attribute_node(attribute)
        .map_or(node.range().start, |a| a.range_value().start);
    reader.src.error_at(
        at,
        MjcfErrorKind::Unsupported(format!("attribute \"{attribute}\" of <{element}>")),
    )
}

/// Reads one `<option>` element into `options` (several are merged in file order).
pub(super) fn read_option<'a, 'input>(reader: &Reader<'a, 'input>, node: Node<'a, 'input>, options: &mut Options) -> Result<(), MjcfError> {
    let el = reader.element(node, &[], MAIN_CLASS)?;
    for a in node.attributes() {
        let known = [
            "timestep",
            "gravity",
            "integrator",
            "density",
            "viscosity",
            "wind",
            "actuatorgroupdisable",
        ];
        if !known.contains(&a.name()) && !NO_EFFECT.contains(&a.name()) {
            return Err(unknown(reader, node, a.name(), "option"));
        }
    }
    if let Some(g) = reader.array::<3>(&el, "gravity")? {
        options.gravity = Vector3::from(g);
    }
    if let Some(raw) = reader.raw(&el, "timestep") {
        let t = reader.numbers(&raw, 1, 1)?[0];
        if t <= 0.0 {
            return Err(reader.error(
                &raw,
                MjcfErrorKind::BadNumber {
                    attribute: "timestep".into(),
                    value: raw.value.into(),
                    expected: "must be positive".into(),
                },
            ));
        }
        options.timestep = Some(t);
    }
    match reader.keyword(&el, "integrator", &["Euler", "RK4", "implicit", "implicitfast"], 4)? {
        0 => options.integrator = Integrator::Euler,
        1 => options.integrator = Integrator::Rk4,
        2 => options.integrator = Integrator::Implicit,
        3 => options.integrator = Integrator::ImplicitFast,
        _ => {}
    }
    if let Some(raw) = reader.raw(&el, "integrator") {
        options.foreign_integrator = (options.integrator != Integrator::Euler).then_some(raw.pos);
    }
    options.density = reader.nonnegative(&el, "density", options.density)?;
    options.viscosity = reader.nonnegative(&el, "viscosity", options.viscosity)?;
    if let Some(w) = reader.array::<3>(&el, "wind")? {
        options.wind = Vector3::from(w);
    }
    if let Some(raw) = reader.raw(&el, "actuatorgroupdisable") {
        if !raw.value.trim().is_empty() {
            return Err(reader.error(&raw, MjcfErrorKind::Unsupported("actuatorgroupdisable".into())));
        }
    }
    for child in node.children().filter(Node::is_element) {
        if !child.has_tag_name("flag") {
            return Err(reader.src.error_node(
                child,
                MjcfErrorKind::UnsupportedElement {
                    element: child.tag_name().name().into(),
                    parent: "option".into(),
                },
            ));
        }
        read_flag(reader, child, options)?;
    }
    Ok(())
}

/// One `<flag>` element (module docs).
fn read_flag(reader: &Reader, node: Node, options: &mut Options) -> Result<(), MjcfError> {
    for a in node.attributes() {
        let name = a.name();
        let disabled = match a.value() {
            "enable" => false,
            "disable" => true,
            other => {
                return Err(reader.src.error_at(
                    a.range_value().start,
                    MjcfErrorKind::BadKeyword {
                        attribute: name.into(),
                        value: other.into(),
                        expected: "enable or disable".into(),
                    },
                ))
            }
        };
        match name {
            "gravity" if disabled => options.gravity = Vector3::zeros(),
            "spring" => options.no_springs = disabled,
            "damper" => options.no_dampers = disabled,
            "limit" | "constraint" => options.no_limits |= disabled,
            "gravity" => {}
            "actuation" if disabled => {
                return Err(reader.src.error_at(
                    a.range_value().start,
                    MjcfErrorKind::Unsupported("<flag actuation=\"disable\">".into()),
                ))
            }
            "actuation" => {}
            "override" if !disabled => {
                return Err(reader.src.error_at(
                    a.range_value().start,
                    MjcfErrorKind::Unsupported("<flag override=\"enable\"> (contact parameter override)".into()),
                ))
            }
            "override" => {}
            other if FLAGS_NO_EFFECT.contains(&other) => {}
            other => return Err(unknown(reader, node, other, "flag")),
        }
    }
    Ok(())
}
