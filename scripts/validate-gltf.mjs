// Validates a glTF file with the Khronos glTF validator (npm gltf-validator);
// exits non-zero when it reports any error. Usage:
//   node scripts/validate-gltf.mjs NODE_MODULES_DIR FILE.gltf
import { createRequire } from "node:module";
import { readFile } from "node:fs/promises";
import path from "node:path";

const [modules, file] = process.argv.slice(2);
const require = createRequire(path.resolve(modules, "noop.js"));
const validator = require("gltf-validator");
const bytes = new Uint8Array(await readFile(file));
const report = await validator.validateBytes(bytes, {
  uri: file,
  externalResourceFunction: (uri) =>
    readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
});
const issues = report.issues;
console.log(`${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ${issues.numInfos} infos, ${issues.numHints} hints`);
for (const message of issues.messages.filter((m) => m.severity <= 1)) {
  console.log(`  [${message.severity === 0 ? "error" : "warning"}] ${message.code} ${message.pointer ?? ""}: ${message.message}`);
}
process.exit(issues.numErrors > 0 ? 1 : 0);
