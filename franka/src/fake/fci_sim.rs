//! PyPI's `franka-sim` (a MuJoCo simulator that speaks the Franka network protocol, FCI
//! v10) as the robot an FCI backend test connects to, on 127.0.0.1 only.
//!
//! The simulator would fetch its FR3 model from GitHub on first start; the tests run
//! offline, so [`mjcf`] writes a mesh-free model of the arm from `rb2_robot::franka`'s own
//! kinematics (modified DH) and link inertials, and the server loads it through `FR3_MJCF`.
//! [`FciSim::start`] runs the server from the project's simulator venv (`scripts/setup.sh`
//! installs it into `.venv-franka-sim`) bound to 127.0.0.1 on a free port, and waits until
//! its command port accepts; dropping it kills the process.

use std::fmt::Write as _;
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rb2_robot::franka::{self, DOF};

/// A mesh-free MJCF of the FR3 arm: bodies `fr3_link0`…`fr3_link8` placed by the modified
/// DH rows (each child at RotX(α)·TransX(a)·TransZ(d), its joint about z), the Gaz et al.
/// inertials, the FR3's joint ranges, and the armature of `rb2_robot::franka`.
pub fn mjcf() -> String {
    let mut body = String::new();
    let mut close = String::new();
    let (q_min, q_max) = (franka::FR3_Q_MIN, franka::FR3_Q_MAX);
    for j in 0..DOF {
        let (Some(dh), Some(link)) = (franka::DH.get(j), franka::LINKS.get(j)) else {
            continue;
        };
        let (s, c) = (dh.alpha.sin(), dh.alpha.cos());
        let (hs, hc) = ((dh.alpha / 2.0).sin(), (dh.alpha / 2.0).cos());
        let [ixx, iyy, izz, ixy, ixz, iyz] = link.inertia;
        let [cx, cy, cz] = link.com;
        let n = j + 1;
        let indent = "  ".repeat(n + 2);
        let _ = writeln!(
            body,
            "{indent}<body name=\"fr3_link{n}\" pos=\"{} {} {}\" quat=\"{hc} {hs} 0 0\">\n\
             {indent}  <inertial pos=\"{cx} {cy} {cz}\" mass=\"{}\" \
             fullinertia=\"{ixx} {iyy} {izz} {ixy} {ixz} {iyz}\"/>\n\
             {indent}  <joint name=\"fr3_joint{n}\" axis=\"0 0 1\" range=\"{} {}\" \
             armature=\"{}\" damping=\"0.2\"/>",
            dh.a,
            -s * dh.d,
            c * dh.d,
            link.mass,
            q_min.get(j).copied().unwrap_or(0.0),
            q_max.get(j).copied().unwrap_or(0.0),
            franka::ARMATURE.get(j).copied().unwrap_or(0.1),
        );
        close.insert_str(0, &format!("{indent}</body>\n"));
    }
    let flange = "  ".repeat(DOF + 3);
    format!(
        "<mujoco model=\"rb2_fr3_nomesh\">\n  <compiler angle=\"radian\" balanceinertia=\"true\"/>\n  \
         <worldbody>\n    <body name=\"fr3_link0\">\n      \
         <inertial pos=\"0 0 0.05\" mass=\"3.0\" diaginertia=\"0.01 0.01 0.01\"/>\n\
         {body}{flange}<body name=\"fr3_link8\" pos=\"0 0 {}\"/>\n{close}    </body>\n  \
         </worldbody>\n</mujoco>\n",
        franka::FLANGE_D
    )
}

/// A running simulator; dropping it stops the server.
pub struct FciSim {
    child: Child,
    /// `127.0.0.1:PORT`, the FCI command address.
    pub address: String,
    /// The model file and the server's log; removed on drop.
    dir: tempfile::TempDir,
}

/// The simulator venv's Python this build found (`franka/build.rs`), if any.
pub fn python() -> Option<PathBuf> {
    option_env!("RB2_FRANKA_SIM_PYTHON").map(PathBuf::from)
}

/// The server, bound to 127.0.0.1 (the CLI binds every interface), without its gripper.
const SERVE: &str = "import sys\n\
from franka_sim import FrankaSimServer\n\
server = FrankaSimServer(host='127.0.0.1', port=int(sys.argv[1]), enable_gripper=False)\n\
try:\n    server.start()\nfinally:\n    server.stop()\n";

impl FciSim {
    /// Starts the simulator with `python` (see [`python`]); `enforce_motion_limits` makes it
    /// abort motions that break the robot's own limits, as the real controller does. The
    /// tests leave that off: on a loaded host without a realtime kernel the 1 kHz loop misses
    /// cycles, and the simulator's jerk check then aborts a motion that is within every limit
    /// (seen: 5,025 rad/s³ against 5,000 during a slow home move while the suite ran).
    pub fn start(python: &Path, enforce_motion_limits: bool) -> Result<FciSim, String> {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| format!("no free port: {e}"))?
            .port();
        let dir = tempfile::Builder::new()
            .prefix("rb2-fci-sim-")
            .tempdir()
            .map_err(|e| format!("a temporary directory: {e}"))?;
        let model = dir.path().join("fr3.xml");
        std::fs::write(&model, mjcf()).map_err(|e| format!("{}: {e}", model.display()))?;
        let log = std::fs::File::create(dir.path().join("sim.log")).map_err(|e| e.to_string())?;
        let err = log.try_clone().map_err(|e| e.to_string())?;
        let child = Command::new(python)
            .args(["-c", SERVE, &port.to_string()])
            .env("FR3_MJCF", &model)
            .env(
                "FRANKA_SIM_ENFORCE_MOTION_LIMITS",
                if enforce_motion_limits { "1" } else { "0" },
            )
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err)
            .spawn()
            .map_err(|e| format!("{}: {e}", python.display()))?;
        let mut sim = FciSim {
            child,
            address: format!("127.0.0.1:{port}"),
            dir,
        };
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            if TcpStream::connect(&sim.address).is_ok() {
                return Ok(sim);
            }
            if let Ok(Some(status)) = sim.child.try_wait() {
                return Err(format!("franka-sim exited ({status}): {}", sim.log()));
            }
            if Instant::now() > until {
                return Err(format!(
                    "franka-sim did not listen within 60 s: {}",
                    sim.log()
                ));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// What the server printed so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.path().join("sim.log")).unwrap_or_default()
    }
}

impl Drop for FciSim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
