// Mounts Foxglove Studio's <App> (from @foxglove/studio-base's bundle, see index.html) the way
// the studio-web package does, but with an in-memory layout store holding the layout served at
// /layout.json (id "viewer-test"), so a deep link `?layoutId=viewer-test&ds=remote-file&ds.url=...`
// opens the log with that layout (or `ds=foxglove-websocket&ds.url=ws://...` a live connection). The layout goes through the same migration as
// "Import from file" (LayoutManager.saveNewLayout -> migratePanelsState).
(async function main() {
  const studio = window;
  const LAYOUT_ID = "viewer-test";

  class MemoryAppConfiguration {
    constructor() { this.values = new Map(); this.listeners = new Map(); }
    get(key) { return this.values.get(key); }
    async set(key, value) {
      this.values.set(key, value);
      for (const cb of this.listeners.get(key) ?? []) cb(value);
    }
    addChangeListener(key, cb) {
      if (!this.listeners.has(key)) this.listeners.set(key, new Set());
      this.listeners.get(key).add(cb);
    }
    removeChangeListener(key, cb) { this.listeners.get(key)?.delete(cb); }
  }

  class MemoryLayoutStorage {
    constructor(initial) { this.byNamespace = new Map([["local", new Map(initial.map((l) => [l.id, l]))]]); }
    ns(namespace) {
      if (!this.byNamespace.has(namespace)) this.byNamespace.set(namespace, new Map());
      return this.byNamespace.get(namespace);
    }
    async list(namespace) { return [...this.ns(namespace).values()]; }
    async get(namespace, id) { return this.ns(namespace).get(id); }
    async put(namespace, layout) { this.ns(namespace).set(layout.id, layout); return layout; }
    async delete(namespace, id) { this.ns(namespace).delete(id); }
    async importLayouts({ fromNamespace, toNamespace }) {
      for (const l of this.ns(fromNamespace).values()) this.ns(toNamespace).set(l.id, l);
    }
  }

  const data = await (await fetch("/layout.json")).json();
  const layout = studio.migrateLayout({
    id: LAYOUT_ID,
    name: "viewer-test",
    permission: "CREATOR_WRITE",
    baseline: { data, savedAt: new Date().toISOString() },
    working: undefined,
    syncInfo: undefined,
  });

  studio.overwriteFetch();
  await studio.waitForFonts();
  await studio.initI18n();

  const props = {
    deepLinks: [window.location.href],
    dataSources: [
      new studio.McapLocalDataSourceFactory(),
      new studio.RemoteDataSourceFactory(),
      new studio.FoxgloveWebSocketDataSourceFactory(),
    ],
    appConfiguration: new MemoryAppConfiguration(),
    layoutStorage: new MemoryLayoutStorage([layout]),
    extensionLoaders: [],
    enableLaunchPreferenceScreen: false,
    enableGlobalCss: true,
  };
  window.ReactDOM.render(window.React.createElement(studio.App, props), document.getElementById("root"));
  window.__viewerHostMounted = true;
})().catch((err) => {
  console.error("viewer host failed", err);
  window.__viewerHostError = String(err && err.stack ? err.stack : err);
});
