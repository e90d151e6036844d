// The behaviour tree as an indented graph: one row per node in pre-order, a status dot,
// the node's kind, its name and its feedback message. Running nodes (the running path) are
// highlighted; a failing node can be marked.
"use strict";
window.TT = window.TT || {};

TT.KIND_GLYPH = { sequence: "→", selector: "?", parallel: "⇉", decorator: "◇", composite: "○", leaf: "•" };
TT.STATUS_NAME = { R: "RUNNING", S: "SUCCESS", F: "FAILURE", I: "INVALID" };
TT.STATUS_LETTER = { RUNNING: "R", SUCCESS: "S", FAILURE: "F", INVALID: "I" };

TT.Tree = class {
  constructor(el, nodes) {
    this.el = el;
    this.nodes = nodes;
    this.rows = [];
    this.status = nodes.map(() => "I");
    el.textContent = "";
    const depth = [];
    for (const n of nodes) {
      depth[n.id] = n.parent < 0 ? 0 : depth[n.parent] + 1;
      const row = document.createElement("div");
      row.className = "node status-I kind-" + (n.kind || "leaf");
      row.dataset.id = String(n.id);
      row.title = (n.type || "") + (n.slot ? " (slot " + n.slot + ")" : "");
      const guide = document.createElement("span");
      guide.className = "guide";
      guide.style.width = (depth[n.id] * 16) + "px";
      const dot = document.createElement("span");
      dot.className = "dot";
      const kind = document.createElement("span");
      kind.className = "kind";
      kind.textContent = TT.KIND_GLYPH[n.kind] || "•";
      const name = document.createElement("span");
      name.className = "name";
      name.textContent = n.name;
      const fb = document.createElement("span");
      fb.className = "feedback";
      row.append(guide, dot, kind, name, fb);
      el.appendChild(row);
      this.rows.push({ row, fb });
    }
  }

  // statuses: a string or array of letters R/S/F/I, one per node
  setStatus(statuses, feedback, failing) {
    for (let k = 0; k < this.rows.length; k++) {
      const s = statuses[k] || "I";
      const r = this.rows[k];
      let cls = "node status-" + s + " kind-" + (this.nodes[k].kind || "leaf");
      if (failing === k) cls += " failing";
      if (r.row.className !== cls) r.row.className = cls;
      const msg = (feedback && feedback[k]) || "";
      if (r.fb.textContent !== msg) r.fb.textContent = msg;
      r.row.dataset.status = TT.STATUS_NAME[s];
    }
    this.status = Array.from(statuses);
  }
};
