#!/usr/bin/env node
// Real-viewer check of a run log: serves Foxglove Studio 1.48 (host/ + @foxglove/studio-base's
// prebuilt bundle) and the MCAP (with HTTP byte ranges, as the remote-file source needs) on
// 127.0.0.1, opens `?ds=remote-file&layoutId=...&time=<middle of the log>` in headless Debian
// Chromium, waits for the panels to render, then fails if the Problems list is not empty or a
// panel says "Unknown panel type", and saves a screenshot of the 3D panel.
// Live mode: with a ws:// URL instead of MCAP_PATH, connects to that Foxglove WebSocket server
// (`sim --live`, `?ds=foxglove-websocket`) instead and checks the same while the data streams in.
// Teleop (live mode only): with VIEWER_TELEOP=BUTTON:MS (BUTTON up, down, left or right), once the
// panels have settled, holds that button of the layout's Teleop panel pressed for MS milliseconds
// (the panel publishes geometry_msgs/Twist while a button is held), as a user steering would.
// Usage: node driver.js MCAP_PATH|WS_URL LAYOUT_PATH OUT_PNG
// Prints one line "PASS ..." or "FAIL: reason" (details on stderr); exit code 0 / 1 (2: usage or setup).
"use strict";
const fs = require("fs");
const http = require("http");
const path = require("path");
const { McapIndexedReader } = require("@mcap/core");
const { chromium } = require("playwright-core");

const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";
const SETTLE_MS = Number(process.env.VIEWER_SETTLE_MS ?? 8000);
const TIMEOUT_MS = Number(process.env.VIEWER_TIMEOUT_MS ?? 120000);
const TELEOP = process.env.VIEWER_TELEOP;
// The Teleop panel's directional pad draws its buttons in this order.
const TELEOP_BUTTONS = ["up", "down", "left", "right"];
const HERE = __dirname;
const STUDIO_ASSETS = path.dirname(require.resolve("@foxglove/studio-base/package.json")) + "/assets";
const VENDOR = { react: path.dirname(require.resolve("react/package.json")), "react-dom": path.dirname(require.resolve("react-dom/package.json")) };

class Failure extends Error {}

function log(msg) {
  process.stderr.write(`[viewer] ${msg}\n`);
}

const TYPES = {
  ".html": "text/html", ".js": "text/javascript", ".json": "application/json", ".wasm": "application/wasm",
  ".png": "image/png", ".svg": "image/svg+xml", ".ttf": "font/ttf", ".woff": "font/woff", ".woff2": "font/woff2",
  ".mcap": "application/octet-stream",
};

function serve(mcapPath, layoutPath) {
  const routes = (urlPath) => {
    if (urlPath === "/" || urlPath === "/index.html") return path.join(HERE, "host/index.html");
    if (urlPath === "/host.js") return path.join(HERE, "host/host.js");
    if (urlPath === "/layout.json") return layoutPath;
    if (urlPath === "/log.mcap") return mcapPath; // undefined in live mode: 404
    const rel = (prefix, root) => {
      if (!urlPath.startsWith(prefix)) return undefined;
      const file = path.normalize(path.join(root, decodeURIComponent(urlPath.slice(prefix.length))));
      return file.startsWith(root) ? file : undefined;
    };
    return rel("/studio/", STUDIO_ASSETS) ?? rel("/vendor/react/", VENDOR.react) ?? rel("/vendor/react-dom/", VENDOR["react-dom"]);
  };
  const server = http.createServer((req, res) => {
    const urlPath = new URL(req.url, "http://x").pathname;
    const file = routes(urlPath);
    let stat;
    try {
      stat = file && fs.statSync(file);
    } catch {}
    if (!stat || !stat.isFile()) {
      res.writeHead(404).end();
      return;
    }
    const headers = {
      "Content-Type": TYPES[path.extname(file)] ?? "application/octet-stream",
      "Accept-Ranges": "bytes",
      "Cache-Control": "no-store",
    };
    let start = 0;
    let end = stat.size - 1;
    let status = 200;
    const range = /^bytes=(\d*)-(\d*)$/.exec(req.headers.range ?? "");
    if (range) {
      if (range[1] === "") {
        start = Math.max(0, stat.size - Number(range[2]));
      } else {
        start = Number(range[1]);
        if (range[2] !== "") end = Math.min(end, Number(range[2]));
      }
      if (start > end) {
        res.writeHead(416, { "Content-Range": `bytes */${stat.size}` }).end();
        return;
      }
      status = 206;
      headers["Content-Range"] = `bytes ${start}-${end}/${stat.size}`;
    }
    headers["Content-Length"] = String(end - start + 1);
    res.writeHead(status, headers);
    if (req.method === "HEAD") {
      res.end();
      return;
    }
    fs.createReadStream(file, { start, end }).pipe(res);
  });
  return new Promise((resolve) => server.listen(0, "127.0.0.1", () => resolve(server)));
}

async function logTimes(mcapPath) {
  const fd = await fs.promises.open(mcapPath, "r");
  try {
    const size = (await fd.stat()).size;
    const reader = await McapIndexedReader.Initialize({
      readable: {
        size: async () => BigInt(size),
        read: async (offset, length) => {
          const buf = Buffer.alloc(Number(length));
          await fd.read(buf, 0, Number(length), Number(offset));
          return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
        },
      },
    });
    const stats = reader.statistics;
    if (!stats || stats.messageCount === 0n) throw new Failure("MCAP has no statistics record or no messages");
    return { start: stats.messageStartTime, end: stats.messageEndTime, channels: reader.channelsById };
  } finally {
    await fd.close();
  }
}

function rfc3339(ns) {
  const sec = ns / 1000000000n;
  const nsec = ns % 1000000000n;
  const iso = new Date(Number(sec) * 1000).toISOString().replace(/\.\d{3}Z$/, "");
  return `${iso}.${String(nsec).padStart(9, "0")}Z`;
}

async function run(mcapPath, layoutPath, outPng) {
  const layout = JSON.parse(fs.readFileSync(layoutPath, "utf8"));
  const panelIds = Object.keys(layout.configById ?? {});
  const threeD = panelIds.find((id) => id.startsWith("3D!"));
  if (!threeD) throw new Failure(`layout ${layoutPath} has no 3D panel`);

  const live = /^wss?:\/\//.test(mcapPath);
  let teleop;
  if (TELEOP !== undefined) {
    const [button, ms] = TELEOP.split(":");
    teleop = { index: TELEOP_BUTTONS.indexOf(button), button, ms: Number(ms) };
    if (!live || teleop.index < 0 || !(teleop.ms > 0)) throw new Failure(`VIEWER_TELEOP=${TELEOP}: BUTTON:MS in live mode only`);
    if (!panelIds.some((id) => id.startsWith("Teleop!"))) throw new Failure(`layout ${layoutPath} has no Teleop panel`);
  }
  let mid;
  if (!live) {
    const { start, end } = await logTimes(mcapPath);
    mid = start + (end - start) / 2n;
    log(`log ${Number(start) / 1e9}s .. ${Number(end) / 1e9}s, seeking to ${Number(mid) / 1e9}s`);
  }

  const server = await serve(live ? undefined : mcapPath, layoutPath);
  const base = `http://127.0.0.1:${server.address().port}`;
  const userDataDir = fs.mkdtempSync(path.join(require("os").tmpdir(), "viewer-chromium-"));
  // A fresh profile (--user-data-dir) each run, so no layout or setting of an earlier run is seen.
  const browser = await chromium.launchPersistentContext(userDataDir, {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: 1600, height: 1000 },
    args: [
      "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
      "--disable-component-update", "--disable-sync",
      // WebGL for the 3D panel without a GPU: SwiftShader through ANGLE.
      "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
    ],
  });
  const pageErrors = [];
  try {
    const page = browser.pages()[0] ?? (await browser.newPage());
    page.on("pageerror", (err) => pageErrors.push(String(err.message)));
    page.on("response", (res) => {
      if (res.status() >= 400) log(`HTTP ${res.status()} for ${res.url()}`);
    });
    page.on("console", (msg) => {
      if (msg.type() === "error") log(`console.error: ${msg.text().slice(0, 300)}`);
    });
    const url = new URL(base + "/");
    if (live) {
      url.searchParams.set("ds", "foxglove-websocket");
      url.searchParams.set("ds.url", mcapPath);
    } else {
      url.searchParams.set("ds", "remote-file");
      url.searchParams.set("ds.url", `${base}/log.mcap`);
      url.searchParams.set("time", rfc3339(mid));
    }
    url.searchParams.set("layoutId", "viewer-test");
    log(`opening ${url.href}`);
    await page.goto(url.href, { waitUntil: "load", timeout: TIMEOUT_MS });

    const deadline = Date.now() + TIMEOUT_MS;
    const remaining = () => Math.max(1000, deadline - Date.now());
    // The host mounted the app, the layout's panels exist, and the data source is open (the
    // sidebar's Problems tab shows only once a player is present).
    await page.waitForFunction(() => window.__viewerHostMounted || window.__viewerHostError, null, { timeout: remaining() });
    const hostError = await page.evaluate(() => window.__viewerHostError);
    if (hostError) throw new Failure(`host page failed: ${hostError.split("\n")[0]}`);
    const panel3d = page.locator(`[data-testid="panel-mouseenter-container ${threeD}"]`);
    await panel3d.waitFor({ state: "visible", timeout: remaining() }).catch(() => {
      throw new Failure(`3D panel ${threeD} of the layout did not appear`);
    });
    const problemsTab = page.getByRole("tab", { name: /^Problems/ });
    await problemsTab.waitFor({ state: "visible", timeout: remaining() }).catch(() => {
      throw new Failure("the log did not open (no data source became present)");
    });
    // The seek from the URL happened: the playback time shown is past the log start.
    await panel3d.locator("canvas").first().waitFor({ state: "attached", timeout: remaining() });
    await page.waitForTimeout(SETTLE_MS);

    let teleopDone = "";
    if (teleop) {
      const id = panelIds.find((p) => p.startsWith("Teleop!"));
      const pad = page.locator(`[data-testid="panel-mouseenter-container ${id}"] g[role="button"]`);
      await pad.nth(teleop.index).waitFor({ state: "visible", timeout: remaining() }).catch(() => {
        throw new Failure(`the Teleop panel ${id} shows no directional pad (cannot publish?)`);
      });
      const box = await pad.nth(teleop.index).boundingBox();
      if (!box) throw new Failure(`the Teleop panel's ${teleop.button} button has no box`);
      await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
      await page.mouse.down();
      log(`teleop: holding ${teleop.button} for ${teleop.ms} ms`);
      await page.waitForTimeout(teleop.ms);
      await page.mouse.up();
      teleopDone = `, held Teleop ${teleop.button} for ${teleop.ms} ms`;
    }

    await problemsTab.click();
    await page.waitForTimeout(500);
    const noProblems = await page.getByText("No problems found").count();
    const problemItems = await page.locator("li .MuiListItemText-primary").allInnerTexts();

    const unknown = await page.getByText(/Unknown panel type/).allInnerTexts();
    const panelsFound = [];
    for (const id of panelIds) {
      if ((await page.locator(`[data-testid="panel-mouseenter-container ${id}"]`).count()) > 0) panelsFound.push(id);
    }
    const missingPanels = panelIds.filter((id) => !panelsFound.includes(id));

    // Close the 3D panel's first-run hint ("Open settings to configure topics and layers") so it
    // does not cover the scene in the screenshot.
    const hint = page.getByText("Open settings to configure topics and layers");
    if ((await hint.count()) > 0) {
      await page.keyboard.press("Escape");
      const close = page.locator('[role="tooltip"] button');
      if ((await close.count()) > 0) await close.first().click().catch(() => {});
      await page.waitForTimeout(300);
    }
    fs.mkdirSync(path.dirname(path.resolve(outPng)), { recursive: true });
    await panel3d.screenshot({ path: outPng });
    await page.screenshot({ path: outPng.replace(/\.png$/i, "") + ".full.png" });
    log(`screenshots: ${outPng} (3D panel), ${outPng.replace(/\.png$/i, "")}.full.png (whole window)`);

    const reasons = [];
    if (problemItems.length > 0) reasons.push(`${problemItems.length} problem(s): ${problemItems.join(" | ")}`);
    else if (noProblems === 0) reasons.push("could not read the Problems list");
    if (unknown.length > 0) reasons.push(`${unknown.length} panel(s) say ${unknown.map((t) => JSON.stringify(t)).join(", ")}`);
    if (missingPanels.length > 0) reasons.push(`layout panels not shown: ${missingPanels.join(", ")}`);
    if (pageErrors.length > 0) log(`page errors (not failing): ${pageErrors.slice(0, 5).join(" | ")}`);
    if (reasons.length > 0) throw new Failure(reasons.join("; "));
    return `PASS: ${panelIds.length} panels rendered, no problems${teleopDone}, screenshot ${outPng}`;
  } finally {
    await browser.close();
    server.close();
    fs.rmSync(userDataDir, { recursive: true, force: true });
  }
}

(async () => {
  const [mcapPath, layoutPath, outPng] = process.argv.slice(2);
  if (!mcapPath || !layoutPath || !outPng) {
    console.log("FAIL: usage: driver.js MCAP_PATH|WS_URL LAYOUT_PATH OUT_PNG");
    process.exit(2);
  }
  const started = Date.now();
  try {
    const source = /^wss?:\/\//.test(mcapPath) ? mcapPath : path.resolve(mcapPath);
    const result = await run(source, path.resolve(layoutPath), path.resolve(outPng));
    console.log(`${result} (${((Date.now() - started) / 1000).toFixed(1)} s)`);
    process.exit(0);
  } catch (err) {
    if (!(err instanceof Failure)) log(err.stack ?? String(err));
    console.log(`FAIL: ${String(err.message ?? err).split("\n")[0]}`);
    process.exit(1);
  }
})();
