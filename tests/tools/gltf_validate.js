#!/usr/bin/env node
// Validate glTF / GLB files with the Khronos glTF validator (npm package gltf-validator).
//
// Usage: node gltf_validate.js MODULE_DIR FILE...   (MODULE_DIR: the node_modules folder
// holding gltf-validator). Prints one JSON object {file: report} on stdout, where report is
// the validator's own report (issues.numErrors, issues.numWarnings, issues.messages, info).
// External resources (.bin, images) are loaded relative to each file.
"use strict";
const fs = require("fs");
const path = require("path");

const [moduleDir, ...files] = process.argv.slice(2);
const validator = require(path.resolve(moduleDir, "gltf-validator"));

async function validate(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  return validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 200,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        const full = path.resolve(path.dirname(file), decodeURIComponent(uri));
        fs.readFile(full, (err, data) => (err ? reject(err.toString()) : resolve(data)));
      }),
  });
}

(async () => {
  const out = {};
  for (const file of files) {
    try {
      out[file] = await validate(file);
    } catch (err) {
      out[file] = { error: String(err) };
    }
  }
  process.stdout.write(JSON.stringify(out));
})();
