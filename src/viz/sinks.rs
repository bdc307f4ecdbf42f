//! Where a recording goes: an `.rrd` file, a viewer spawned here, a viewer elsewhere; several at
//! once. A viewer that cannot be reached is left out with a one-line hint, never a hang.

use std::path::PathBuf;

use super::VizError;

/// Where a recording goes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Sinks {
    /// Save to this `.rrd` file.
    pub save: Option<PathBuf>,
    /// Start a viewer (`rerun` on PATH) and stream to it.
    pub spawn: bool,
    /// Stream to a running viewer, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    pub connect: Option<String>,
}

impl Sinks {
    /// No sink at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.save.is_none() && !self.spawn && self.connect.is_none()
    }
}

/// Rerun's ends of the sinks that could be opened.
pub(super) type Opened = Vec<Box<dyn rerun::sink::LogSink>>;

/// The sinks' Rerun ends, and one-line hints for those left out (no viewer).
///
/// # Errors
/// Only if the file cannot be created.
pub(super) fn open_sinks(sinks: &Sinks) -> Result<(Opened, Vec<String>), VizError> {
    use rerun::sink::LogSink;
    let mut hints = Vec::new();
    let mut out: Vec<Box<dyn LogSink>> = Vec::new();
    if let Some(path) = &sinks.save {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| VizError::Open {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
        }
        let file = rerun::sink::FileSink::new(path).map_err(|e| VizError::Open {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        out.push(Box::new(file));
    }
    if sinks.spawn {
        match rerun::spawn(&rerun::SpawnOptions::default()) {
            Ok(info) => {
                let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
                match grpc_sink(&url) {
                    Ok(sink) => out.push(sink),
                    Err(e) => hints.push(e),
                }
            }
            Err(e) => hints.push(format!(
                "no viewer spawned ({}); running headless. Install one with `pip install \
                 rerun-sdk==0.36.3`",
                first_line(&e.to_string())
            )),
        }
    }
    if let Some(url) = &sinks.connect {
        match grpc_sink(url) {
            Ok(sink) => out.push(sink),
            Err(e) => hints.push(e),
        }
    }
    Ok((out, hints))
}

fn first_line(s: &str) -> &str {
    s.lines().find(|l| !l.trim().is_empty()).unwrap_or(s).trim()
}

/// A gRPC sink to a viewer at `url`, if something listens there (so that a viewer that is not
/// running gives a hint at once instead of a 5 s flush timeout later).
fn grpc_sink(url: &str) -> Result<Box<dyn rerun::sink::LogSink>, String> {
    use std::str::FromStr as _;
    let uri = rerun::external::re_uri::ProxyUri::from_str(url)
        .map_err(|e| format!("viewer URL {url}: {e}"))?;
    let origin = &uri.origin;
    let address = format!("{}:{}", origin.host, origin.port);
    let reachable = std::net::ToSocketAddrs::to_socket_addrs(&address)
        .ok()
        .and_then(|mut a| a.next())
        .is_some_and(|a| {
            std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(1500)).is_ok()
        });
    if !reachable {
        return Err(format!(
            "no viewer at {url}; running without it (start one with `rerun`)"
        ));
    }
    Ok(Box::new(rerun::sink::GrpcSink::new(uri)))
}
