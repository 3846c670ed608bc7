// Validates glTF/GLB files with the Khronos glTF validator (npm gltf-validator).
//
//   RESECT_GLTF_VALIDATOR=DIR node tools/check_gltf.cjs FILE...
//
// DIR is the npm prefix the validator is installed under (tools/deps.sh,
// resect_gltf_validator). External buffers are read relative to each file. Prints
// the counts and every message; exits 1 when any file has an error or a warning.
const fs = require("fs");
const path = require("path");
const prefix = process.env.RESECT_GLTF_VALIDATOR;
const validator = require(prefix ? path.join(prefix, "node_modules", "gltf-validator") : "gltf-validator");

async function check(file) {
  const r = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
    uri: file,
    maxIssues: 0,
    externalResourceFunction: (uri) =>
      Promise.resolve(new Uint8Array(fs.readFileSync(path.join(path.dirname(file), decodeURIComponent(uri))))),
  });
  const i = r.issues;
  console.log(`  ${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`);
  for (const m of i.messages) console.log(`    ${m.severity} ${m.code} ${m.pointer || ""}: ${m.message}`);
  return i.numErrors + i.numWarnings;
}

(async () => {
  let bad = 0;
  for (const f of process.argv.slice(2)) bad += await check(f);
  console.log(bad ? "check_gltf: FAILED" : `check_gltf: ${process.argv.length - 2} files valid, no warnings`);
  process.exit(bad ? 1 : 0);
})().catch((e) => {
  console.error(`check_gltf: ${e.stack || e}`);
  process.exit(1);
});
