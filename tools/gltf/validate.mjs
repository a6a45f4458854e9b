// Validates glTF files with the Khronos glTF validator (npm gltf-validator), installed into
// tools/gltf/node_modules by tools/test.sh:
//
//     node tools/gltf/validate.mjs FILE.glb [FILE ...]
//
// Prints each file's error and warning counts, then its errors and warnings; exits 1 if any file
// has an error.
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

let failed = false;
for (const path of process.argv.slice(2)) {
  const data = new Uint8Array(await readFile(path));
  const report = await validator.validateBytes(data, { maxIssues: 100 });
  const { numErrors, numWarnings } = report.issues;
  console.log(JSON.stringify({ path, errors: numErrors, warnings: numWarnings }));
  for (const m of report.issues.messages) {
    if (m.severity <= 1) {
      const kind = m.severity === 0 ? "error" : "warning";
      console.log(`  ${kind} ${m.code}: ${m.message} (${m.pointer ?? ""})`);
    }
  }
  failed ||= numErrors > 0;
}
process.exit(failed ? 1 : 0);
