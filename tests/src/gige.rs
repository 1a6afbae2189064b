//! Aravis's GigE Vision camera emulator (`arv-fake-gv-camera-0.8`, from aravis-tools): a real
//! device on the loopback interface, speaking GVCP and GVSP on UDP, with packet loss on demand.
//! It binds the standard control port (3956) of 127.0.0.1, so one runs at a time: holding an
//! [`Emulator`] holds the one turn.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tokio::sync::{Mutex, MutexGuard};

pub const EMULATOR: &str = "/usr/bin/arv-fake-gv-camera-0.8";
/// Where the emulator listens; its device answers to this address.
pub const ADDRESS: &str = "127.0.0.1";
/// GigE Vision's control port, "0F74" in /proc/net/udp.
const GVCP_PORT_HEX: &str = "0F74";

static TURN: Mutex<()> = Mutex::const_new(());

/// A running emulator, killed on drop.
#[derive(Debug)]
pub struct Emulator {
    pub serial: String,
    lost_per_thousand: u32,
    child: Option<Child>,
    _turn: MutexGuard<'static, ()>,
}

impl Emulator {
    /// Waits for the turn, then starts the emulator with serial number `serial`, losing
    /// `lost_per_thousand` stream packets per thousand; returns once its control port is bound.
    pub async fn start(serial: &str, lost_per_thousand: u32) -> Emulator {
        let turn = TURN.lock().await;
        let mut emulator = Emulator {
            serial: serial.into(),
            lost_per_thousand,
            child: None,
            _turn: turn,
        };
        emulator.spawn();
        emulator
    }

    fn spawn(&mut self) {
        assert!(
            std::path::Path::new(EMULATOR).exists(),
            "{EMULATOR} is missing: ./dev.sh installs aravis-tools"
        );
        let child = Command::new(EMULATOR)
            .args(["-i", ADDRESS, "-s", &self.serial])
            .args(["-r", &self.lost_per_thousand.to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start the GigE Vision emulator");
        self.child = Some(child);
        let started = Instant::now();
        while !control_port_bound() {
            assert!(
                started.elapsed() < crate::PATIENCE,
                "the emulator did not bind {ADDRESS}:3956"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Kills the emulator: the camera is gone, as when its cable is pulled.
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// Starts it again on the same address, with the same serial number.
    pub fn restart(&mut self) {
        self.kill();
        self.spawn();
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Whether some socket has 127.0.0.1:3956 bound (the kernel's UDP table).
fn control_port_bound() -> bool {
    let table = std::fs::read_to_string("/proc/net/udp").unwrap_or_default();
    table
        .lines()
        .any(|line| line.split_whitespace().nth(1) == Some(&format!("0100007F:{GVCP_PORT_HEX}")))
}
