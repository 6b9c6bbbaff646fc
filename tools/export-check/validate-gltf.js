// Runs the Khronos glTF validator over .glb / .gltf files (external buffers
// resolved relative to each file) and fails unless every file has 0 errors
// and 0 warnings. Usage: node validate-gltf.js VALIDATOR_DIR FILE...
'use strict';
const fs = require('fs');
const path = require('path');

async function main() {
  const [validatorDir, ...files] = process.argv.slice(2);
  const validator = require(path.resolve(validatorDir));
  if (files.length === 0) {
    console.error('validate-gltf: no files given');
    process.exit(2);
  }
  let failed = 0;
  for (const file of files) {
    const bytes = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(bytes, {
      uri: path.basename(file),
      maxIssues: 100,
      externalResourceFunction: (uri) =>
        new Promise((resolve, reject) => {
          fs.readFile(path.join(path.dirname(file), decodeURIComponent(uri)), (err, data) =>
            err ? reject(err.toString()) : resolve(new Uint8Array(data)));
        }),
    });
    const i = report.issues;
    const status = i.numErrors === 0 && i.numWarnings === 0 ? 'ok' : 'FAIL';
    console.log(`${status} ${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`);
    for (const m of i.messages) {
      if (m.severity <= 1 || status === 'FAIL') {
        console.log(`    [${['error', 'warning', 'info', 'hint'][m.severity]}] ${m.code} ${m.pointer || ''}: ${m.message}`);
      }
    }
    if (status !== 'ok') failed++;
  }
  if (failed > 0) {
    console.error(`validate-gltf: ${failed} of ${files.length} files have errors or warnings`);
    process.exit(1);
  }
  console.log(`validate-gltf: ${files.length} files, 0 errors, 0 warnings`);
}

main().catch((e) => {
  console.error(`validate-gltf: ${e}`);
  process.exit(2);
});
