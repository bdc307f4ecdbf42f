//! Where a recording goes: an `.rrd` file, a viewer spawned here, a viewer elsewhere; several at
//! once. A viewer that cannot be reached is left out with a one-line hint, never a hang.

use std::path::{Path, PathBuf};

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
    /// Serve the web viewer and the data on this machine (`run --web`): no Python needed.
    pub web: Option<WebViewer>,
}

/// The web viewer a run serves on localhost: the page (HTML and Wasm, shipped inside the `rerun`
/// crate) on `page_port`, the data over gRPC on `data_port`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WebViewer {
    pub page_port: u16,
    pub data_port: u16,
    /// Open the page in the default browser (where there is a display).
    pub open_browser: bool,
}

impl Default for WebViewer {
    /// Rerun's web port, and the gRPC port after a native viewer's.
    fn default() -> Self {
        Self {
            page_port: 9090,
            data_port: 9877,
            open_browser: false,
        }
    }
}

impl Sinks {
    /// No sink at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.save.is_none() && !self.spawn && self.connect.is_none() && self.web.is_none()
    }
}

/// What a sink is, for the layout it gets (`blueprint::Layout`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SinkKind {
    /// The `.rrd` file: reviewed later.
    File,
    /// A native viewer, live.
    Viewer,
    /// The web viewer served here, live.
    Web,
}

/// Rerun's ends of the sinks that could be opened, each with what it is.
pub(super) type Opened = Vec<(Box<dyn rerun::sink::LogSink>, SinkKind)>;

/// A web viewer being served: the page's server (it stops when dropped) and its address.
pub struct ServedWebViewer {
    _page: re_web_viewer_server::WebViewerServer,
    /// The page, with the data's address in it: what a browser opens.
    pub url: String,
}

/// `rerun+http://…` as a URL query value.
fn percent_encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                char::from(b).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// Starts the web viewer's two servers on 127.0.0.1: the data (a gRPC sink the recording logs
/// to, which keeps what it was sent for a browser that connects later) and the page.
///
/// # Errors
/// A one-line hint: a port is taken, or the page cannot be served.
pub(super) fn serve_web(
    web: &WebViewer,
) -> Result<(Box<dyn rerun::sink::LogSink>, ServedWebViewer), String> {
    let taken = |port: u16, what: &str| {
        format!("no web viewer: port {port} ({what}) is in use on this machine")
    };
    if std::net::TcpListener::bind(("127.0.0.1", web.data_port)).is_err() {
        return Err(taken(web.data_port, "the data"));
    }
    let data = rerun::grpc_server::GrpcServerSink::new(
        "127.0.0.1",
        web.data_port,
        rerun::ServerOptions::default(),
    )
    .map_err(|e| format!("no web viewer: {e}"))?;
    let data_url = format!("rerun+http://127.0.0.1:{}/proxy", web.data_port);
    let page = rerun::web_viewer::WebViewerConfig {
        bind_ip: "127.0.0.1".into(),
        web_port: re_web_viewer_server::WebViewerServerPort(web.page_port),
        connect_to: vec![data_url.clone()],
        open_browser: web.open_browser,
        ..Default::default()
    }
    .host_web_viewer()
    .map_err(|e| format!("{}: {e}", taken(web.page_port, "the page")))?;
    let url = format!(
        "http://127.0.0.1:{}/?url={}",
        web.page_port,
        percent_encode(&data_url)
    );
    Ok((Box::new(data), ServedWebViewer { _page: page, url }))
}

/// A recording served to a browser (`capwalk view`): the page and the data, for as long as it is
/// kept.
pub struct ServedRecording {
    /// The page, with the data's address in it.
    pub page: ServedWebViewer,
    _data: Box<dyn rerun::sink::LogSink>,
    /// How far the file could be read (a cut recording is served up to its cut).
    pub status: super::readback::ReadStatus,
    /// Messages served (both stores: the run and its layout).
    pub messages: usize,
}

/// Why a recording cannot be served.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Read(#[from] super::readback::ReadError),
    /// A port is taken, or the page cannot be served: a one-line hint.
    #[error("{0}")]
    Web(String),
}

/// Serves the recording in `path` to a browser on this machine, as `run --web` serves a run:
/// the web viewer's page and, over gRPC, every message of the file (kept for a browser that
/// connects later). The recording's own layout (the whole run: `blueprint::Layout::Review`)
/// is made active, so that a browser does not keep one of its own. The file is read before
/// anything is served: a file that is no recording binds no port.
///
/// # Errors
/// The file cannot be read as a recording, or a port is taken.
pub fn serve_recording(path: &Path, web: &WebViewer) -> Result<ServedRecording, ServeError> {
    let mut messages = Vec::new();
    let status = super::readback::for_each_message(path, |msg| {
        messages.push(match msg {
            rerun::log::LogMsg::BlueprintActivationCommand(cmd) => {
                rerun::log::LogMsg::BlueprintActivationCommand(
                    rerun::external::re_log_types::BlueprintActivationCommand {
                        make_active: true,
                        ..cmd
                    },
                )
            }
            other => other,
        });
    })?;
    let (data, page) = serve_web(web)
        .map_err(|e| ServeError::Web(format!("{e} (`--port` and `--data-port` choose others)")))?;
    let count = messages.len();
    data.send_all(messages);
    Ok(ServedRecording {
        page,
        _data: data,
        status,
        messages: count,
    })
}

/// The sinks' Rerun ends, and one-line hints for those left out (no viewer).
///
/// # Errors
/// Only if the file cannot be created.
pub(super) fn open_sinks(
    sinks: &Sinks,
) -> Result<(Opened, Vec<String>, Option<ServedWebViewer>), VizError> {
    use rerun::sink::LogSink;
    let mut hints = Vec::new();
    let mut out: Opened = Vec::new();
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
        let file = super::merging_sink::MergingFileSink::new(file);
        out.push((Box::new(file) as Box<dyn LogSink>, SinkKind::File));
    }
    if sinks.spawn {
        match spawn_viewer("rerun", VIEWER_PORT, &viewer_log_path()) {
            Ok(url) => match grpc_sink(&url) {
                Ok(sink) => out.push((sink, SinkKind::Viewer)),
                Err(e) => hints.push(e),
            },
            Err(e) => hints.push(e),
        }
    }
    let mut served = None;
    if let Some(web) = &sinks.web {
        match serve_web(web) {
            Ok((sink, page)) => {
                out.push((sink, SinkKind::Web));
                hints.push(format!("web viewer: {} (open it in a browser)", page.url));
                served = Some(page);
            }
            Err(e) => hints.push(format!("{e}; running without it")),
        }
    }
    if let Some(url) = &sinks.connect {
        match grpc_sink(url) {
            Ok(sink) => out.push((sink, SinkKind::Viewer)),
            Err(e) => hints.push(e),
        }
    }
    Ok((out, hints, served))
}

/// The port a spawned viewer listens on (Rerun's default).
pub const VIEWER_PORT: u16 = 9876;

/// Where a spawned viewer's own output goes: a file, never the terminal the run draws on.
#[must_use]
pub fn viewer_log_path() -> PathBuf {
    std::env::temp_dir().join("capwalk-viewer.log")
}

/// Whether something accepts connections on `port` of this machine.
fn listening(port: u16) -> bool {
    let address = std::net::SocketAddr::from(([127, 0, 0, 1], port));
    std::net::TcpStream::connect_timeout(&address, std::time::Duration::from_millis(200)).is_ok()
}

/// How long a spawned viewer is given to listen (the `pip` launcher starts in a few seconds).
const VIEWER_START_S: f64 = 20.0;

/// A viewer to stream to: one already listening on `port` (started by the person), or a new one
/// started here (`exe`, e.g. `rerun` on PATH) with its output in `log`, once it listens. Returns
/// its URL; the error is the one-line hint of why there is none.
fn spawn_viewer(exe: &str, port: u16, log: &std::path::Path) -> Result<String, String> {
    use std::os::unix::process::CommandExt as _;
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    if listening(port) {
        return Ok(url);
    }
    let file = std::fs::File::create(log)
        .map_err(|e| format!("no viewer: cannot write its log {}: {e}", log.display()))?;
    let err = file
        .try_clone()
        .map_err(|e| format!("no viewer: its log {}: {e}", log.display()))?;
    let mut child = std::process::Command::new(exe)
        .arg(format!("--port={port}"))
        .arg("--memory-limit=75%")
        .arg("--expect-data-soon")
        .stdin(std::process::Stdio::null())
        .stdout(file)
        .stderr(err)
        // Its own process group: a Ctrl-C meant for the run does not close the viewer.
        .process_group(0)
        .spawn()
        .map_err(|e| {
            format!(
                "no viewer spawned ({e}); running headless. Install one with `pip install \
                 rerun-sdk==0.36.3`"
            )
        })?;
    let start = std::time::Instant::now();
    while start.elapsed().as_secs_f64() < VIEWER_START_S {
        if listening(port) {
            return Ok(url);
        }
        // The `pip` launcher starts the viewer and exits 0; anything else is a failure.
        if let Ok(Some(status)) = child.try_wait()
            && !status.success()
        {
            return Err(format!(
                "the viewer did not start ({status}; its output: {}); running headless",
                log.display()
            ));
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    Err(format!(
        "the viewer did not listen on port {port} within {VIEWER_START_S:.0} s (its output: \
         {}); running headless",
        log.display()
    ))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A stand-in for `rerun`: says something on stdout and stderr, then listens on the port it
    /// is given until killed.
    const FAKE_VIEWER: &str = "#!/usr/bin/env python3
import socket, sys, time
port = int([a for a in sys.argv if a.startswith('--port=')][0].split('=')[1])
print('viewer: starting', flush=True)
print('viewer: a warning', file=sys.stderr, flush=True)
time.sleep(0.3)
s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind(('127.0.0.1', port)); s.listen(4)
time.sleep(30)
";

    fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free port")
    }

    #[test]
    fn a_spawned_viewer_is_waited_for_and_its_output_goes_to_its_log() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = std::env::temp_dir().join(format!("capwalk-viewer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let exe = dir.join("rerun");
        std::fs::write(&exe, FAKE_VIEWER).expect("fake viewer");
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        let log = dir.join("viewer.log");
        let port = free_port();
        let url = spawn_viewer(exe.to_str().expect("utf-8 path"), port, &log);
        assert_eq!(url, Ok(format!("rerun+http://127.0.0.1:{port}/proxy")));
        let text = std::fs::read_to_string(&log).expect("the log");
        assert!(
            text.contains("viewer: starting") && text.contains("viewer: a warning"),
            "{text}"
        );
        // A second run finds it listening and does not start another.
        assert!(spawn_viewer("/nonexistent/rerun", port, &log).is_ok());
        let _ = std::process::Command::new("pkill")
            .args(["-f", exe.to_str().unwrap_or_default()])
            .status();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn no_viewer_is_said_only_when_there_is_none() {
        let log = std::env::temp_dir().join(format!("capwalk-noviewer-{}.log", std::process::id()));
        let e = spawn_viewer("/nonexistent/rerun", free_port(), &log).expect_err("none");
        assert!(e.starts_with("no viewer spawned"), "{e}");
        let _ = std::fs::remove_file(&log);
    }
}
