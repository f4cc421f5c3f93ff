//! `drivelab serve`: the web UI on 127.0.0.1 — vehicles, scenarios, runs with live plots,
//! results, comparisons — over a JSON API the pages themselves use (`/api/openapi.json`).
//!
//! * [`api`] — the routes, request parsing (every bad request a 4xx with a message naming the
//!   field), the OpenAPI document;
//! * [`vehicles`] — presets and workspace vehicles as forms (the file reader's own fields,
//!   units from the key, help from the file's comments), validation by the reader itself,
//!   saving new vehicle files;
//! * [`live`] — runs started from the UI: a thread per run through the same `execute` as
//!   `drivelab run`, live samples for the WebSocket, pacing, cancel;
//! * `drivelab_report::decimate` — a run's recorded signals, min/max-decimated for overviews
//!   and at full resolution for a zoomed window;
//! * `assets/` — the page, its script and style, uPlot: compiled into the binary, no CDN.
//!
//! **Key design decision:** the UI owns no simulation code and no storage of its own. A UI
//! run is `drivelab run` with a watcher, writes the same folder layout and the same catalog
//! rows (`drivelab_io::catalog`), so the CLI and the UI see each other's runs.

pub mod api;
pub mod guard;
pub mod live;
pub mod vehicles;

#[cfg(test)]
mod tests;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use crate::Res;

/// Settings of the server.
#[derive(clap::Args, Clone)]
pub struct ServeArgs {
    /// Port on 127.0.0.1 (0: any free port, printed at start).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Workspace: catalog.sqlite, vehicles/, runs/ (shared with `drivelab run --workspace`).
    #[arg(long, env = "DRIVELAB_WORKSPACE", default_value = "drivelab-out")]
    pub workspace: PathBuf,
}

/// What every request handler shares.
pub struct AppState {
    pub workspace: PathBuf,
    pub catalog: drivelab_io::catalog::Catalog,
    pub live: live::Registry,
}

/// Serves `state` on 127.0.0.1:`port` from a background thread (for `drivelab realtime
/// --live-port`); returns the bound address once listening.
pub fn serve_in_background(state: Arc<AppState>, port: u16) -> Result<SocketAddr, String> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("live-server".into())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    let _ = tx.send(Err(format!("cannot start the live server: {e}")));
                    return;
                }
            };
            rt.block_on(async move {
                let addr = SocketAddr::from(([127, 0, 0, 1], port));
                let listener = match tokio::net::TcpListener::bind(addr).await {
                    Ok(l) => l,
                    Err(e) => {
                        let _ = tx.send(Err(format!("--live-port {port}: {e}")));
                        return;
                    }
                };
                let _ = tx.send(listener.local_addr().map_err(|e| e.to_string()));
                let _ = axum::serve(listener, api::router(state)).await;
            });
        })
        .map_err(|e| format!("cannot start the live server: {e}"))?;
    rx.recv()
        .map_err(|_| "the live server did not start".to_string())?
}

pub fn serve(a: &ServeArgs) -> Res {
    let catalog = drivelab_io::catalog::Catalog::open(&a.workspace)?;
    let swept = catalog.sweep()?;
    std::fs::create_dir_all(a.workspace.join("vehicles"))
        .map_err(|e| format!("{}: {e}", a.workspace.join("vehicles").display()))?;
    let workspace = std::fs::canonicalize(&a.workspace)
        .map_err(|e| format!("{}: {e}", a.workspace.display()))?;
    let state = Arc::new(AppState {
        workspace,
        catalog,
        live: live::Registry::default(),
    });
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| format!("cannot start the server runtime: {e}"))?;
    rt.block_on(async move {
        let addr = SocketAddr::from(([127, 0, 0, 1], a.port));
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        let bound = listener
            .local_addr()
            .map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        println!(
            "drivelab serve: http://{bound}/  (workspace {}, {} runs in the catalog{}; Ctrl-C stops)",
            state.workspace.display(),
            state.catalog.list().map(|l| l.len()).unwrap_or(0),
            if swept > 0 {
                format!(", {swept} marked interrupted")
            } else {
                String::new()
            }
        );
        let app = api::router(state);
        axum::serve(listener, app)
            .with_graceful_shutdown(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await
            .map_err(|e| format!("server: {e}"))?;
        Ok::<(), String>(())
    })?;
    Ok(())
}
