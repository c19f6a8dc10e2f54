// Validates glTF 2.0 / GLB / VRM files with the Khronos glTF-Validator (tests/third_party).
// Usage: node validate_gltf.js FILE...   Prints one JSON line per file (errors, warnings, the
// first messages); exits 1 if any file has an error.
const fs = require('fs');
const path = require('path');
const validator = require(path.join(__dirname, '..', 'third_party', 'gltf-validator'));

async function check(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(bytes, {
    uri: file,
    maxIssues: 50,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
  const issues = report.issues;
  const first = issues.messages.slice(0, 5).map((m) => `${m.severity}:${m.code}:${m.pointer || ''}`);
  console.log(JSON.stringify({file, errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos, first}));
  return issues.numErrors;
}

(async () => {
  let errors = 0;
  for (const f of process.argv.slice(2)) errors += await check(f);
  process.exit(errors > 0 ? 1 : 0);
})().catch((e) => {
  console.error('validate_gltf: ' + e);
  process.exit(2);
});
