// Run the Khronos glTF validator (npm package gltf-validator) on files; print one JSON report per
// file, as a JSON array on stdout. Used by usdsmile.export.validator (and tests).
//   node web/validate.mjs FILE.glb [FILE2.glb ...]
import { readFile } from "node:fs/promises";
import { createRequire } from "node:module";
import path from "node:path";

const require = createRequire(import.meta.url);
const validator = require("gltf-validator");

const reports = [];
for (const file of process.argv.slice(2)) {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 200,
    externalResourceFunction: (uri) => readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))),
  });
  reports.push({ file, ...report });
}
process.stdout.write(JSON.stringify(reports) + "\n");
