// The browser checks' reporting: `check` prints `ok: …` or fails the run with `FAIL: …`.
export const fail = (what) => {
  console.error(`FAIL: ${what}`);
  process.exit(1);
};
export const check = (ok, what) => {
  if (!ok) fail(what);
  console.log(`ok: ${what}`);
};
