//! A real MQTT broker (Debian's mosquitto) on a free loopback port, and a foreign subscriber
//! (mosquitto_sub) whose lines a test reads: the parts of a cell rovisd publishes to.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Where Debian installs the broker (not on a user's PATH: it is in sbin).
pub const MOSQUITTO: &str = "/usr/sbin/mosquitto";

/// A free loopback port, found by binding port 0 and letting it go.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .expect("a free loopback port")
        .port()
}

/// A running mosquitto; stopped (SIGTERM, so that it saves its persistence file) on drop.
#[derive(Debug)]
pub struct Broker {
    pub port: u16,
    child: Child,
}

impl Broker {
    /// Starts mosquitto on `port` (anonymous clients allowed, loopback only), keeping its
    /// sessions in `state` across restarts; returns once it accepts connections.
    pub fn start(port: u16, state: &Path) -> Self {
        // Started as root, mosquitto drops to its own user, which must be able to write there.
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(state, std::fs::Permissions::from_mode(0o777))
            .expect("open the broker's state folder");
        let config = state.join("mosquitto.conf");
        std::fs::write(
            &config,
            format!(
                "listener {port} 127.0.0.1\nallow_anonymous true\npersistence true\npersistence_location {}/\nlog_dest stderr\n",
                state.display()
            ),
        )
        .expect("write mosquitto.conf");
        let child = Command::new(MOSQUITTO)
            .arg("-c")
            .arg(&config)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mosquitto (dev.sh installs it)");
        let started = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                started.elapsed() < crate::PATIENCE,
                "mosquitto did not listen on {port}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        Self { port, child }
    }

    /// Stops it as an operator would (SIGTERM) and waits for it to exit.
    pub fn stop(mut self) {
        self.terminate();
    }

    fn terminate(&mut self) {
        let _ = Command::new("kill")
            .arg(self.child.id().to_string())
            .status();
        let _ = self.child.wait();
    }
}

impl Drop for Broker {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            self.terminate();
        }
    }
}

/// mosquitto_sub on `topic` (QoS 1), printing `topic payload` per message; its lines arrive on
/// a channel.
#[derive(Debug)]
pub struct Subscriber {
    child: Child,
    lines: mpsc::Receiver<String>,
}

impl Subscriber {
    /// Subscribes to `topic` on the broker at `port`. With `session`, as that client id with a
    /// persistent session (messages published while it is away wait for it in the broker).
    pub fn start(port: u16, topic: &str, session: Option<&str>) -> Self {
        let mut command = Command::new("mosquitto_sub");
        command.args(["-h", "127.0.0.1", "-p", &port.to_string(), "-t", topic]);
        command.args(["-q", "1", "-v"]);
        if let Some(id) = session {
            command.args(["-c", "-i", id]);
        }
        let mut child = command
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mosquitto_sub (dev.sh installs mosquitto-clients)");
        let stdout = child.stdout.take().expect("piped stdout");
        let (sender, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if sender.send(line).is_err() {
                    return;
                }
            }
        });
        Self { child, lines }
    }

    /// The next message as (topic, payload), waiting at most [`crate::PATIENCE`].
    pub fn next(&self) -> (String, String) {
        self.next_within(crate::PATIENCE)
            .expect("a message within the patience")
    }

    /// The next message on `topic`, skipping others.
    pub fn next_on(&self, topic: &str) -> String {
        loop {
            let (on, payload) = self.next();
            if on == topic {
                return payload;
            }
        }
    }

    /// The next message, if one arrives within `wait`.
    pub fn next_within(&self, wait: Duration) -> Option<(String, String)> {
        self.lines.recv_timeout(wait).ok().map(|line| {
            let (topic, payload) = line.split_once(' ').unwrap_or((line.as_str(), ""));
            (topic.to_owned(), payload.to_owned())
        })
    }
}

impl Drop for Subscriber {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
