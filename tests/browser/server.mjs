// Starts the real rovisd binary (built by `cargo test`) on free ports with its embedded default
// cameras, in a fresh data directory, and answers its HTTP base URL once it listens.

import { spawn } from "node:child_process";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { createInterface } from "node:readline";

const root = resolve(dirname(fileURLToPath(import.meta.url)), "../..");

export function rovisdBinary() {
  return process.env.ROVISD || join(process.env.CARGO_TARGET_DIR || join(root, "target"), "debug", "rovisd");
}

export async function startRovisd({ env = {} } = {}) {
  const dataDir = mkdtempSync(join(tmpdir(), "rovis-browser-"));
  const child = spawn(
    rovisdBinary(),
    ["--grpc-addr", "127.0.0.1:0", "--http-addr", "127.0.0.1:0", "--data-dir", dataDir],
    { env: { ...process.env, RUST_LOG: "warn", ...env }, stdio: ["ignore", "pipe", "inherit"] },
  );
  const line = await new Promise((resolveLine, reject) => {
    child.once("error", reject);
    child.once("exit", (code) => reject(new Error(`rovisd exited with ${code} before listening`)));
    createInterface({ input: child.stdout }).once("line", resolveLine);
  });
  const http = /http=(\S+)/.exec(line)?.[1];
  if (!http) throw new Error(`no http= in rovisd's listening line ${JSON.stringify(line)}`);
  const base = http.startsWith("http") ? http : `http://${http}`;
  return {
    base,
    async stop() {
      child.kill("SIGTERM");
      await new Promise((done) => (child.exitCode !== null ? done() : child.once("exit", done)));
      rmSync(dataDir, { recursive: true, force: true });
    },
  };
}

/** Waits until every camera delivered a frame (GET /readyz answers 200). */
export async function ready(base, timeoutMs = 60000) {
  const until = Date.now() + timeoutMs;
  for (;;) {
    const response = await fetch(`${base}/readyz`).catch(() => null);
    if (response?.ok) return;
    if (Date.now() > until) throw new Error(`rovisd at ${base} not ready after ${timeoutMs} ms`);
    await new Promise((done) => setTimeout(done, 200));
  }
}
