// Validates every glTF file under the given folders (default: the scenes/
// folder above this one) with the Khronos glTF validator, the reference
// implementation of the glTF 2.0 specification's rules. Prints each file's
// counts and every issue of severity error or warning; exits 1 when any file
// has an error, or a warning that is not listed in ALLOWED_WARNINGS with the
// reason we accept it.
//
//     npm ci && node validate.mjs ..
import fs from "node:fs";
import path from "node:path";
import process from "node:process";
import { fileURLToPath } from "node:url";
import validator from "gltf-validator";

// Warnings that a scene may carry, each with why it is accepted.
const ALLOWED_WARNINGS = {};

function gltfFiles(dir) {
  const out = [];
  for (const entry of fs.readdirSync(dir, { withFileTypes: true })) {
    const p = path.join(dir, entry.name);
    if (entry.isDirectory()) {
      if (entry.name !== "node_modules") out.push(...gltfFiles(p));
    } else if (/\.(gltf|glb)$/i.test(entry.name)) {
      out.push(p);
    }
  }
  return out.sort();
}

async function validate(file) {
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) =>
      fs.promises.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))),
  });
  return report;
}

const here = path.dirname(fileURLToPath(import.meta.url));
const roots = process.argv.length > 2 ? process.argv.slice(2) : [path.join(here, "..")];
const files = roots.flatMap((r) => gltfFiles(path.resolve(r)));
if (files.length === 0) {
  console.error(`no .gltf or .glb file under ${roots.join(", ")}`);
  process.exit(1);
}
let failed = 0;
for (const file of files) {
  const { issues } = await validate(file);
  const bad = issues.messages.filter(
    (m) => m.severity === 0 || (m.severity === 1 && !(m.code in ALLOWED_WARNINGS)),
  );
  const rel = path.relative(process.cwd(), file);
  console.log(
    `${bad.length ? "FAIL" : "ok  "} ${rel}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ` +
      `${issues.numInfos} infos, ${issues.numHints} hints`,
  );
  for (const m of issues.messages.filter((m) => m.severity <= 1)) {
    const tag = m.severity === 0 ? "error" : m.code in ALLOWED_WARNINGS ? "allowed warning" : "warning";
    console.log(`    ${tag} ${m.code} at ${m.pointer ?? "-"}: ${m.message}`);
  }
  if (bad.length) failed += 1;
}
console.log(`${files.length - failed} of ${files.length} files valid`);
process.exit(failed ? 1 : 0);
