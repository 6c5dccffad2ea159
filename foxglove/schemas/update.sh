#!/usr/bin/env bash
# Refreshes the vendored Foxglove JSON schemas in this folder from the npm package
# @foxglove/schemas (its `@foxglove/schemas/jsonschema` export), pinned below.
# Usage: foxglove/schemas/update.sh [VERSION]   (needs node and npm; writes <Name>.json here)
set -euo pipefail
VERSION="${1:-2.1.0}"
NAMES=(FrameTransforms SceneUpdate Log)
here="$(cd "$(dirname "$0")" && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && npm pack --silent "@foxglove/schemas@$VERSION" >/dev/null && tar xzf foxglove-schemas-*.tgz)
node - "$tmp/package" "$here" "${NAMES[@]}" <<'JS'
const [pkg, out, ...names] = process.argv.slice(2);
const fs = require("fs");
const path = require("path");
const schemas = require(path.join(pkg, "jsonschema.js"));
for (const name of names) {
  const schema = schemas[name];
  if (!schema) throw new Error(`@foxglove/schemas has no JSON schema ${name}`);
  // Same formatting as the .json files in foxglove-sdk's schemas/jsonschema folder.
  fs.writeFileSync(path.join(out, `${name}.json`), JSON.stringify(schema, null, 2) + "\n");
  console.log(`wrote ${name}.json (${schema.title})`);
}
JS
echo "@foxglove/schemas $VERSION" > "$here/VERSION"
