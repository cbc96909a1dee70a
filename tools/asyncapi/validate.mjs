// Validate an AsyncAPI document with the AsyncAPI parser, and (optionally) frames against its
// message payload schemas with ajv.
//
//   node validate.mjs DOCUMENT.json [FRAMES.json]
//
// FRAMES.json: [{"message": "<message id in components.messages>", "payload": {...}}, ...]
// Prints one JSON object: {"errors": [parser diagnostics of severity error],
// "warnings": n, "messages": [ids], "checked": {id: count}, "failures": [first 20 failures]}.
// Exit code: 0 when the document is valid and every frame matches its message, 1 otherwise.

import { readFileSync } from "node:fs";
import { Parser } from "@asyncapi/parser";
import Ajv from "ajv";
import addFormats from "ajv-formats";

const [docPath, framesPath] = process.argv.slice(2);
if (!docPath) {
  console.error("usage: node validate.mjs DOCUMENT.json [FRAMES.json]");
  process.exit(2);
}
const text = readFileSync(docPath, "utf8");
const parser = new Parser();
const { document, diagnostics } = await parser.parse(text);
// severity: 0 error, 1 warning, 2 info, 3 hint (spectral's DiagnosticSeverity)
const errors = diagnostics.filter((d) => d.severity === 0)
  .map((d) => ({ code: d.code, message: d.message, path: d.path }));
const out = { errors, warnings: diagnostics.filter((d) => d.severity === 1).length,
  messages: [], checked: {}, failures: [] };
let ok = errors.length === 0 && document !== undefined;

if (document !== undefined) {
  const ajv = new Ajv({ strict: false, allErrors: true });
  addFormats(ajv);
  const validators = new Map();
  for (const message of document.components().messages()) {
    out.messages.push(message.id());
    validators.set(message.id(), ajv.compile(message.payload().json()));
  }
  if (framesPath) {
    const frames = JSON.parse(readFileSync(framesPath, "utf8"));
    frames.forEach((frame, index) => {
      const validate = validators.get(frame.message);
      if (!validate) {
        ok = false;
        out.failures.push({ index, message: frame.message, errors: ["no such message"] });
        return;
      }
      out.checked[frame.message] = (out.checked[frame.message] || 0) + 1;
      if (!validate(frame.payload)) {
        ok = false;
        if (out.failures.length < 20) {
          out.failures.push({ index, message: frame.message, errors: validate.errors,
            payload: frame.payload });
        }
      }
    });
  }
}
console.log(JSON.stringify(out));
process.exit(ok ? 0 : 1);
