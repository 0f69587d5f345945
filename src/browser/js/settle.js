// `(mark, window) => {ready, idle, timers}`, evaluated in the page's own world
// (not the isolated one: the page's timers and DOM changes are what it sees).
//
// The network shows requests, but not what an action sets off inside the
// page: DOM changes, and timers it scheduled (a debounced search box, a click
// handler that fetches after a delay). The first call on a document installs a
// MutationObserver and a setTimeout wrapper; every call reports
// - ready: document.readyState,
// - idle: milliseconds since the last DOM mutation or firing of a tracked timer,
// - timers: tracked timers not yet fired or cleared.
// `mark` (called just before an action) opens a new tracking window: timers
// created from then until `window` ms after the next unmarked call (the first
// look after the action) are tracked, if due within LATE ms. Outside that
// window the page's own timers (carousels, polls) are not waited for, and a
// timer created inside a tracked one is not tracked, so a chain cannot hold
// the page unsettled.
(mark, window) => {
  // Longer delays are timeouts (a toast's auto-hide, a session warning), not
  // the reaction to the action.
  const LATE = 2000;
  const KEY = Symbol.for('dreamscope.settle');
  const now = () => performance.now();
  let s = globalThis[KEY];
  if (!s) {
    s = { last: now(), opened: now(), until: Infinity, pending: new Set() };
    Object.defineProperty(globalThis, KEY, { value: s });
    new MutationObserver(() => { s.last = now(); }).observe(document, {
      subtree: true, childList: true, attributes: true, characterData: true,
    });
    const setT = globalThis.setTimeout;
    const clearT = globalThis.clearTimeout;
    globalThis.setTimeout = function (fn, delay, ...args) {
      const t = now();
      const ms = Number(delay) || 0;
      if (typeof fn !== 'function' || ms > LATE || t < s.opened || t > s.until) {
        return setT(fn, delay, ...args);
      }
      const id = setT(function () {
        s.pending.delete(id);
        s.last = now();
        return fn.apply(this, arguments);
      }, delay, ...args);
      s.pending.add(id);
      return id;
    };
    globalThis.clearTimeout = function (id) {
      s.pending.delete(id);
      return clearT(id);
    };
  }
  if (mark) {
    s.opened = now();
    s.until = Infinity;
  } else if (s.until === Infinity) {
    s.until = now() + window;
  }
  return {
    ready: document.readyState,
    idle: Math.max(0, now() - s.last),
    timers: s.pending.size,
  };
}
