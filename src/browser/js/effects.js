// What an action can set off, in one evaluation against the live page: the
// element that has or will get the focus, its form (method, action, submit
// controls, quantity fields), whether the action submits that form, and an
// open confirmation dialog. `id` is the element the action names (-1 for a
// key press, which goes to whatever has the focus); `kind` is the action's
// operation; `key` the pressed key (Enter for `type ... [1]`, ModEnter for
// Control+Enter or Meta+Enter, which many comment boxes submit on, '' for none);
// `option` the text (or value) of the option a select action chooses.
(id, kind, key, option) => {
  const squash = (s) => (s || '').replace(/\s+/g, ' ').trim();
  const clip = (s, n) => (s.length > n ? s.slice(0, n - 1) + '\u2026' : s);
  const ds = globalThis.__dreamscope;

  // The element that has the focus, through open shadow roots and readable
  // frames; `hidden` is set when the focus went on into something this
  // script cannot read (a cross-origin frame, an object or embed, a closed
  // shadow root), where no one can tell what a key press does.
  const FRAMES = new Set(['IFRAME', 'FRAME', 'OBJECT', 'EMBED']);
  const FOCUSABLE = new Set(['A', 'AREA', 'BUTTON', 'INPUT', 'SELECT', 'TEXTAREA', 'SUMMARY', 'AUDIO', 'VIDEO', 'DIALOG']);
  function deepActive(doc) {
    let a = doc.activeElement;
    let hidden = false;
    while (a) {
      if (a.shadowRoot && a.shadowRoot.activeElement) { a = a.shadowRoot.activeElement; continue; }
      if (FRAMES.has(a.tagName)) {
        let d = null;
        try { d = a.contentDocument; } catch (e) { d = null; }
        if (d && d.activeElement && d.activeElement !== d.body && d.activeElement !== d.documentElement) {
          a = d.activeElement;
          continue;
        }
        // A readable frame whose body has the focus: keys go to its page.
        if (!d) hidden = true;
        break;
      }
      // The focus stays on a host that cannot take it itself when it sits in
      // the host's closed shadow root.
      if (!a.shadowRoot && a.tagName !== 'BODY' && a.tagName !== 'HTML' && !FOCUSABLE.has(a.tagName)
        && !a.hasAttribute('tabindex') && !a.isContentEditable) hidden = true;
      break;
    }
    return { el: a, hidden };
  }

  const TEXT_INPUTS = new Set(['text', 'email', 'search', 'tel', 'url', 'password', 'number', 'date', 'time',
    'datetime-local', 'month', 'week', '']);
  const typeOf = (el) => (el.tagName === 'INPUT' ? (el.getAttribute('type') || 'text').toLowerCase() : null);
  // A button submits unless its type says otherwise; so do submit and image inputs.
  function isSubmitControl(el) {
    if (el.tagName === 'BUTTON') return (el.getAttribute('type') || 'submit').toLowerCase() === 'submit';
    const t = typeOf(el);
    return t === 'submit' || t === 'image';
  }

  function roleOf(el) {
    const explicit = (el.getAttribute('role') || '').trim().split(/\s+/)[0];
    if (explicit) return explicit;
    switch (el.tagName) {
      case 'A': return el.hasAttribute('href') ? 'link' : 'generic';
      case 'BUTTON': case 'SUMMARY': return 'button';
      case 'SELECT': return (el.multiple || el.size > 1) ? 'listbox' : 'combobox';
      case 'TEXTAREA': return 'textbox';
      case 'INPUT': {
        const t = typeOf(el);
        if (t === 'checkbox' || t === 'radio') return t;
        if (t === 'submit' || t === 'button' || t === 'reset' || t === 'image') return 'button';
        if (t === 'number') return 'spinbutton';
        if (t === 'search') return 'searchbox';
        return 'textbox';
      }
    }
    return el.isContentEditable ? 'textbox' : 'generic';
  }

  function nameOf(el) {
    const doc = el.ownerDocument;
    const by = el.getAttribute('aria-labelledby');
    if (by) {
      const t = squash(by.split(/\s+/).map((i) => { const r = doc.getElementById(i); return r ? r.textContent : ''; }).join(' '));
      if (t) return t;
    }
    const aria = squash(el.getAttribute('aria-label'));
    if (aria) return aria;
    const t = typeOf(el);
    if (t === 'submit' || t === 'button' || t === 'reset') return squash(el.value) || (t === 'reset' ? 'Reset' : 'Submit');
    if (t === 'image') return squash(el.alt) || 'Submit';
    if (el.tagName === 'INPUT' || el.tagName === 'SELECT' || el.tagName === 'TEXTAREA') {
      if (el.labels && el.labels.length) return squash(el.labels[0].textContent);
      return squash(el.getAttribute('placeholder')) || squash(el.getAttribute('title')) || squash(el.getAttribute('name'));
    }
    return squash(el.textContent) || squash(el.getAttribute('title'));
  }

  function describe(el) {
    const d = { role: roleOf(el), name: clip(nameOf(el), 200) };
    const t = typeOf(el);
    if (t !== null) d.input_type = t;
    if (t === 'password') d.password = true;
    if (el.tagName === 'A' && el.href) d.href = String(el.href);
    if (isSubmitControl(el) && el.form) d.submit_control = true;
    return d;
  }

  const QUANTITY = /(^|[^a-z])(qty|quantity|quantities|amount|count)([^a-z]|$)/i;
  function formOf(el, submitter) {
    const form = el.form || (el.closest && el.closest('form'));
    if (!form) return null;
    const controls = Array.from(form.elements);
    const method = ((submitter && submitter.getAttribute('formmethod')) || form.getAttribute('method') || 'get').toLowerCase();
    const action = (submitter && submitter.getAttribute('formaction')) ? submitter.formAction : form.action;
    const f = {
      form,
      json: {
        method,
        action: String(action || location.href),
        submit_controls: controls.filter(isSubmitControl).map((c) => clip(nameOf(c), 200)),
        quantities: controls
          .filter((c) => (c.tagName === 'INPUT' || c.tagName === 'SELECT') && (typeOf(c) === 'number' || QUANTITY.test(c.name || '') || QUANTITY.test(c.id || '')))
          .map((c) => { const q = { name: c.name || c.id || '', value: String(c.value) }; if (c === el) q.target = true; return q; }),
      },
    };
    const confirm = squash(form.getAttribute('data-confirm-label'));
    if (confirm) f.json.confirm_label = confirm;
    return f;
  }

  // A select whose change submits its form: an inline handler that submits,
  // an attribute that says so, or a form without any submit control (only a
  // script can send it, and a change is what it listens to).
  function autoSubmits(el, form) {
    const says = (node) => {
      if (!node || !node.getAttributeNames) return false;
      for (const a of node.getAttributeNames()) {
        const v = (node.getAttribute(a) || '').toLowerCase();
        if (a === 'onchange' || a === 'oninput') { if (/submit|\.click\(|location|navigate/.test(v)) return true; }
        else if (/auto-?submit|submit-?on-?change/.test(a) || (a.startsWith('data-') && /auto-?submit/.test(v))) return true;
      }
      return false;
    };
    return says(el) || says(form) || !Array.from(form.elements).some(isSubmitControl);
  }

  // A select outside any form that acts on change: an inline handler, or
  // options whose values are addresses (the jump menu that sets `location`).
  // The chosen option's address is where it goes; a handler that does
  // something else cannot be read from here, and not knowing is said so.
  const URLISH = /^(\/|\.\.?\/|\?|#|[a-z][a-z0-9+.-]*:)/i;
  function formlessSelect(el, out) {
    const handler = ['onchange', 'oninput', 'onclick'].some((a) => el.hasAttribute(a));
    const addresses = Array.from(el.options).filter((o) => o.value && URLISH.test(o.value.trim()));
    if (!handler && addresses.length === 0) return;
    const chosen = Array.from(el.options).find((o) => squash(o.textContent) === squash(option) || o.value === option);
    if (chosen && chosen.value && URLISH.test(chosen.value.trim())) {
      try { out.navigates_to = String(new URL(chosen.value.trim(), document.baseURI)); return; } catch (e) { /* unreadable below */ }
    }
    if (handler) out.unreadable = 'the list runs a script on change that may navigate or submit';
  }

  function openDialog() {
    let found = null;
    for (const el of document.querySelectorAll('[aria-modal="true"], dialog[open], [role="dialog"], [role="alertdialog"]')) {
      if (el.hidden || (el.closest && el.closest('[hidden]'))) continue;
      if (el.checkVisibility && !el.checkVisibility({ visibilityProperty: true })) continue;
      found = el;
    }
    return found;
  }

  const out = {};
  let el = null;
  if (id >= 0) {
    el = ds && ds.nodes[id];
    if (!el || !el.isConnected) return JSON.stringify({ gone: true });
  } else {
    const active = deepActive(document);
    el = active.el;
    if (el && (el.tagName === 'BODY' || el.tagName === 'HTML')) el = null;
    if (active.hidden) out.unreadable = 'the focus is inside a frame dreamscope cannot read';
  }

  const enter = key === 'Enter' || key === 'ModEnter';
  const activates = enter || key === ' ' || key === 'Space';
  if (el) {
    out.focus = describe(el);
    const t = typeOf(el);
    const textField = (t !== null && TEXT_INPUTS.has(t));
    let submitter = null;
    let submits = false;
    if (kind === 'click' || (kind === 'press' && activates && isSubmitControl(el))) {
      // Enter and Space activate a focused button as a click does.
      if (isSubmitControl(el) && el.form) { submitter = el; submits = true; }
    } else if ((kind === 'type' || kind === 'press') && enter && el.form
      && (textField || (key === 'ModEnter' && el.tagName === 'TEXTAREA'))) {
      // Implicit submission: Enter in a field sends the form with its default
      // button (and Control+Enter in a text area, on the many sites that do so).
      submitter = Array.from(el.form.elements).find(isSubmitControl) || null;
      submits = true;
    }
    const f = formOf(el, submitter);
    if (f) {
      out.form = f.json;
      if (kind === 'select' && el.tagName === 'SELECT' && autoSubmits(el, f.form)) submits = true;
    } else if (kind === 'select' && el.tagName === 'SELECT') {
      formlessSelect(el, out);
    }
    if (submits && out.form) {
      out.submits = true;
      if (submitter) out.submitter = clip(nameOf(submitter), 200);
    }
    if (kind === 'press' && enter && el.tagName === 'A' && el.href) out.navigates_to = String(el.href);
  }

  const dialog = openDialog();
  if (dialog) {
    const title = dialog.getAttribute('aria-labelledby') ? nameOf(dialog) : '';
    const d = {
      title: clip(squash(title || dialog.getAttribute('aria-label') || dialog.textContent), 200),
      buttons: Array.from(dialog.querySelectorAll('button, [role="button"], input[type="submit"], input[type="button"]'))
        .filter((b) => !b.disabled && (!b.checkVisibility || b.checkVisibility()))
        .map((b) => clip(nameOf(b), 200)),
    };
    const active = deepActive(document).el;
    if (active && dialog.contains(active) && active !== dialog) d.focused = clip(nameOf(active), 200);
    out.dialog = d;
  }
  return JSON.stringify(out);
}
