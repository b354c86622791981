(function(){
'use strict';
var D = JSON.parse(document.getElementById('mlg-data').textContent);
var THREE = MeshCat.THREE;
function f64(s){ var b = atob(s), u = new Uint8Array(b.length); for (var i = 0; i < b.length; i++) u[i] = b.charCodeAt(i); return new Float64Array(u.buffer); }
function f32(s){ var b = atob(s), u = new Uint8Array(b.length); for (var i = 0; i < b.length; i++) u[i] = b.charCodeAt(i); return new Float32Array(u.buffer); }
var R2D = 180 / Math.PI;
var B = D.branches.map(function(b){
  var o = {meta: b, M: f64(b.data.M), F: f64(b.data.F), th: f64(b.data.theta_ov), t1: f64(b.data.theta1),
           par: f64(b.data.param), stab: f64(b.data.stability), react: f64(b.data.stop_reaction),
           poses: f32(b.data.poses), tension: {}};
  D.springs.forEach(function(s){ o.tension[s] = f64(b.data.tension[s]); });
  return o;
});
var byId = {}; B.forEach(function(b, k){ byId[b.meta.id] = k; });
var W = 7 * D.nodes.length + 8 * D.elements.length;
var cur = {b: 0, i: 0}, mode = 'branch', timer = null, shownPoint = null;
function node(path){ var n = viewer.scene_tree; for (var k = 0; k < path.length; k++){ n = n.children[path[k]]; if (!n) return null; } return n; }
var nodes = D.nodes.map(function(n){ return node(n.path); });
var elems = D.elements.map(function(p){ return node(p); });
var el = {}; ['theta1','theta_ov','retraction_moment','unlock_force','stability','tension','stop_reaction','frame','label','branch-label']
  .forEach(function(k){ el[k] = document.getElementById('mlg-' + k); });
function fix(v, d){ if (v === null || !isFinite(v)) return 'n/a'; var s = v.toFixed(d === undefined ? 2 : d); return s === '-0.00' ? '0.00' : s; }
function values(b, i){
  var isLP = b.meta.special.some(function(q){ return q.index === i && q.label === 'LP'; });
  var s = b.stab[i], st = isLP ? 'fold' : isFinite(s) ? (s > 0 ? 'stable' : (s < 0 ? 'unstable' : 'fold')) : (b.meta.kind === 'folds' ? 'fold' : (b.meta.kind === 'stop' ? 'on the stop' : 'n/a'));
  var v = {theta1: {value: b.t1[i] * R2D, unit: 'deg'}, theta_ov: {value: b.th[i] * R2D, unit: 'deg'},
           M_act: {value: b.M[i] / 1e3, unit: 'kN*m'}, F_u: {value: b.F[i] / 1e3, unit: 'kN'},
           stiffness: {value: isFinite(s) ? s / 1e3 : null, unit: 'kN*m/rad'}, stability: st,
           stop_reaction: {value: isFinite(b.react[i]) ? b.react[i] : null, unit: 'N*m'}};
  D.springs.forEach(function(sp){ v['tension_' + sp] = {value: b.tension[sp][i] / 1e3, unit: 'kN'}; });
  if (b.meta.parameter !== D.names.M && b.meta.parameter !== D.names.F)
    v[b.meta.parameter] = {value: b.par[i] * b.meta.parameter_scale, unit: b.meta.parameter_unit};
  return v;
}
var WORDS = {LP: 'fold: the gear snaps here', CP: 'cusp: where two folds meet', BP: 'branch point',
             EP: 'end of the traced branch', UZ: 'event', SC: 'stability changes'};
function label(b, i){
  var sp = b.meta.special.filter(function(s){ return s.index === i; }).map(function(s){ return WORDS[s.label] || s.label; });
  if (b.meta.kind === 'stop') sp.push('resting on the stop');
  if (!isFinite(b.react[i])) sp.push('beyond the stop: the stop does not let the gear get here');
  return sp.join(', ');
}
function plain(region){ return region ? region.replace(/_/g, ' ') : ''; }
// position of point i along the page's direction (theta_ov increasing); its own inverse
function pos(b, i){ return b.meta.reversed ? b.meta.n - 1 - i : i; }
function place(b, i){
  var o = i * W, k, n;
  for (k = 0; k < nodes.length; k++, o += 7){
    n = nodes[k]; if (!n) continue;
    n.object.position.set(b.poses[o], b.poses[o+1], b.poses[o+2]);
    n.object.quaternion.set(b.poses[o+3], b.poses[o+4], b.poses[o+5], b.poses[o+6]);
    var s = D.nodes[k].scale; n.object.scale.set(s[0], s[1], s[2]);
    n.object.updateMatrix();
  }
  for (k = 0; k < elems.length; k++, o += 8){
    n = elems[k]; if (!n) continue;
    n.object.position.set(b.poses[o], b.poses[o+1], b.poses[o+2]);
    n.object.quaternion.set(b.poses[o+3], b.poses[o+4], b.poses[o+5], b.poses[o+6]);
    n.object.scale.set(b.poses[o+7], 1, 1);
    n.object.updateMatrix();
  }
  // rendered now, not left to meshcat's loop: deferred to the next animation frame, the cycle's
  // paused animation could draw its own pose over this one (the transforms then disagreed with
  // the kinematics in 2 of 3 runs); one render costs ~7 ms of software WebGL in headless Chromium
  viewer.render();
}
function overlay(v, b, i){
  el['theta1'].textContent = fix(v.theta1.value); el['theta_ov'].textContent = fix(v.theta_ov.value);
  el['retraction_moment'].textContent = fix(v.M_act.value); el['unlock_force'].textContent = fix(v.F_u.value);
  el['stability'].textContent = v.stability + (v.stiffness.value !== null ? ' (K = ' + fix(v.stiffness.value, 1) + ' kN·m/rad)' : '');
  el['tension'].textContent = D.springs.map(function(sp){ return fix(v['tension_' + sp].value, 3); }).join(', ');
  el['stop_reaction'].textContent = fix(v.stop_reaction.value, 1);
  el['frame'].textContent = (pos(b, i) + 1) + '/' + b.meta.n;
  el['label'].textContent = label(b, i);
  el['branch-label'].textContent = b.meta.label + (b.meta.region ? ' [' + plain(b.meta.region) + ']' : '');
}
// the cycle's clip is taken off the gear, not only paused: a paused clip that meshcat's mixer
// applies again (a seek, its time slider) would draw the cycle's pose over the branch point shown;
// playCycle's play() puts it back
function stopCycle(){
  var a = viewer.animator;
  if (a && a.playing) a.pause();
  if (a && mode !== 'branch') a.actions.forEach(function(x){ x.stop(); });
  mode = 'branch';
}
function show(id, index, keep){
  var k = typeof id === 'number' ? id : byId[id];
  if (k === undefined) throw new Error('no branch ' + id);
  var b = B[k], i = Math.max(0, Math.min(b.meta.n - 1, Math.round(index)));
  stopCycle();
  place(b, i);
  var v = values(b, i);
  overlay(v, b, i);
  cursor(b, i);
  shownPoint = {b: k, i: i};
  if (!keep){ cur = {b: k, i: i}; syncControls(); }
  return v;
}
// ---- controls
var sel = document.getElementById('mlg-branch'), slider = document.getElementById('mlg-slider');
B.forEach(function(b, k){ var o = document.createElement('option'); o.value = k; o.textContent = b.meta.label; sel.appendChild(o); });
var drawnParam = null;
function syncControls(){
  sel.value = cur.b; slider.max = B[cur.b].meta.n - 1; slider.value = pos(B[cur.b], cur.i);
  if (B[cur.b].meta.kind !== 'folds' && B[cur.b].meta.parameter !== drawnParam) drawDiagram(B[cur.b].meta.parameter);
}
function stepBy(d){ var b = B[cur.b]; show(cur.b, pos(b, Math.max(0, Math.min(b.meta.n - 1, pos(b, cur.i) + d)))); }
function toEnd(k, last){ var b = B[k]; show(k, pos(b, last ? b.meta.n - 1 : 0)); }
sel.addEventListener('change', function(){ stopPlay(); toEnd(+sel.value, false); });
slider.addEventListener('input', function(){ stopPlay(); show(cur.b, pos(B[cur.b], +slider.value)); });
document.getElementById('mlg-prev').onclick = function(){ stopPlay(); stepBy(-1); };
document.getElementById('mlg-next').onclick = function(){ stopPlay(); stepBy(1); };
function stopPlay(){ if (timer){ clearInterval(timer); timer = null; } }
function play(){
  stopPlay(); if (pos(B[cur.b], cur.i) >= B[cur.b].meta.n - 1) toEnd(cur.b, false);
  timer = setInterval(function(){ if (pos(B[cur.b], cur.i) >= B[cur.b].meta.n - 1){ stopPlay(); return; } stepBy(1); }, 1000 / 20);
}
document.getElementById('mlg-play').onclick = function(){ timer ? stopPlay() : play(); };
var cycleBtn = document.getElementById('mlg-cycle');
function playCycle(){
  stopPlay(); var a = viewer.animator; if (!a) return;
  mode = 'cycle'; a.pause(); a.seek(0); a.play();
}
if (cycleBtn) cycleBtn.onclick = playCycle;
document.addEventListener('keydown', function(e){
  if (e.target && e.target.tagName === 'SELECT') return;
  if (e.key === 'ArrowRight'){ stopPlay(); stepBy(e.shiftKey ? 10 : 1); e.preventDefault(); }
  else if (e.key === 'ArrowLeft'){ stopPlay(); stepBy(e.shiftKey ? -10 : -1); e.preventDefault(); }
  else if (e.key === 'Home'){ stopPlay(); toEnd(cur.b, false); e.preventDefault(); }
  else if (e.key === 'End'){ stopPlay(); toEnd(cur.b, true); e.preventDefault(); }
  else if (e.key === ' '){ timer ? stopPlay() : play(); e.preventDefault(); }
});
// ---- diagrams (plotly.js)
var PAL = ['#1f77b4','#ff7f0e','#2ca02c','#d62728','#9467bd','#8c564b','#e377c2','#7f7f7f','#bcbd22','#17becf'];
var CYCLE_PAL = ['#000000', '#17becf', '#bcbd22'];
function colourOf(b){
  if (b.meta.group === 'stop') return '#555';
  var Fs = B.filter(function(c){ return c.meta.group === 'case' || c.meta.group === 'branch'; }).map(function(c){ return c.meta.unlock_force_N; })
    .filter(function(v, i, a){ return a.indexOf(v) === i; }).sort(function(x, y){ return x - y; });
  // the cycle's three branches: their own colours, none a case's (the cases take PAL in order)
  if (b.meta.group === 'cycle'){ var c = B.filter(function(x){ return x.meta.group === 'cycle'; }).indexOf(b);
    return CYCLE_PAL[c % CYCLE_PAL.length]; }
  var j = Fs.indexOf(b.meta.unlock_force_N); return PAL[(j < 0 ? 0 : j) % PAL.length];
}
function diagramMembers(param){ return B.map(function(b, k){ return k; }).filter(function(k){ return B[k].meta.kind !== 'folds' && B[k].meta.parameter === param; }); }
var diag = document.getElementById('mlg-diagram'), loci = document.getElementById('mlg-loci');
var diagLayout = null;
function xOf(b, i){ return b.par[i] * b.meta.parameter_scale; }
function drawDiagram(param){
  drawnParam = param;
  var traces = [], shapes = [], ann = [], members = diagramMembers(param), seen = {}, interesting = [];
  members.forEach(function(k){
    var b = B[k], col = colourOf(b), grp = b.meta.group === 'case' ? 'F_u = ' + (b.meta.unlock_force_N / 1e3) + ' kN' + (b.meta.region ? ' (' + plain(b.meta.region) + ')' : '') : b.meta.label;
    [true, false].forEach(function(stable){
      var x = [], y = [], cd = [], any = false;
      for (var i = 0; i < b.meta.n; i++){
        var s = b.stab[i], isSt = isFinite(s) ? s > 0 : true;
        var inSeg = isSt === stable || (i > 0 && ((isFinite(b.stab[i-1]) ? b.stab[i-1] > 0 : true) === stable));
        if (inSeg){ x.push(xOf(b, i)); y.push(b.th[i] * R2D); cd.push([k, i]); any = true; }
        else if (x.length && x[x.length-1] !== null){ x.push(null); y.push(null); cd.push(null); }
      }
      if (!any) return;
      traces.push({x: x, y: y, customdata: cd, type: 'scatter', mode: 'lines', name: grp, legendgroup: grp,
        showlegend: stable && !seen[grp], line: {color: col, width: b.meta.group === 'stop' ? 5 : 2, dash: stable ? 'solid' : 'dash'},
        hovertemplate: b.meta.label + '<br>' + param + ' = %{x:.3f} ' + b.meta.parameter_unit + '<br>theta_ov = %{y:.2f} deg<br>' + (stable ? 'stable' : 'unstable') + '<extra></extra>'});
      if (stable) seen[grp] = true;
    });
    b.meta.special.forEach(function(sp){
      if (sp.label !== 'LP' && sp.label !== 'CP' && sp.label !== 'BP') return;
      // no text beside the marker (folds of several branches sit close: the labels stacked up);
      // the legend's key names the marker once
      traces.push({x: [xOf(b, sp.index)], y: [b.th[sp.index] * R2D], customdata: [[k, sp.index]], type: 'scatter', mode: 'markers',
        marker: {symbol: sp.label === 'LP' ? 'diamond' : 'star', size: 10, color: col, line: {color: '#000', width: 1}},
        showlegend: false, legendgroup: 'folds',
        hovertemplate: (WORDS[sp.label] || sp.label) + '<br>' + b.meta.label + '<br>%{x:.3f} ' + b.meta.parameter_unit + ', %{y:.2f} deg<extra></extra>'});
      interesting.push([xOf(b, sp.index), b.th[sp.index] * R2D]);
    });
    b.meta.jumps.forEach(function(j){
      interesting.push([j[0] * b.meta.parameter_scale, j[1] * R2D], [j[0] * b.meta.parameter_scale, j[2] * R2D]);
      ann.push({x: j[0] * b.meta.parameter_scale, y: j[2] * R2D, ax: j[0] * b.meta.parameter_scale, ay: j[1] * R2D, xref: 'x', yref: 'y', axref: 'x', ayref: 'y',
        showarrow: true, arrowhead: 2, arrowwidth: 1.5, arrowcolor: col, text: ''});
      shapes.push({type: 'line', x0: j[0] * b.meta.parameter_scale, x1: j[0] * b.meta.parameter_scale, y0: j[1] * R2D, y1: j[2] * R2D, line: {color: col, width: 1, dash: 'dot'}});
    });
  });
  if (D.stop_angle !== null){
    shapes.push({type: 'line', xref: 'paper', x0: 0, x1: 1, y0: D.stop_angle * R2D, y1: D.stop_angle * R2D, line: {color: '#555', width: 1, dash: 'dot'}});
    ann.push({xref: 'paper', x: 0.01, y: D.stop_angle * R2D, text: 'stop', showarrow: false, yshift: -9, font: {size: 11, color: '#555'}, xanchor: 'left'});
  }
  // the key: what solid, dashed and the markers mean
  [['stable (solid)', 'solid', null], ['unstable (dashed)', 'dash', null], ['fold: the gear snaps', null, 'diamond']].forEach(function(e){
    traces.push({x: [null], y: [null], type: 'scatter', mode: e[1] ? 'lines' : 'markers', name: e[0], legendgroup: 'key: ' + e[0],
      line: {color: '#333', width: 2, dash: e[1] || 'solid'}, marker: {symbol: e[2] || 'circle', size: 10, color: '#fff', line: {color: '#000', width: 1}},
      hoverinfo: 'skip', showlegend: true});
  });
  var unit = members.length ? B[members[0]].meta.parameter_unit : '';
  var all = [];
  members.forEach(function(k){ var b = B[k]; for (var i = 0; i < b.meta.n; i++) all.push([xOf(b, i), b.th[i] * R2D]); });
  ranges.whole = box(all, null);
  // the part that matters: the folds and jumps (and zero load), where the branches turn; the
  // rest of a trace runs on to its bounds (+-60 kN*m) and is one click away ("whole branches")
  if (interesting.length && param === D.names.M) interesting.push([0, null]);
  ranges.folds = interesting.length ? box(all, zoomX(interesting, ranges.whole.x)) : ranges.whole;
  var r = ranges[rangeMode] || ranges.whole;
  diagLayout = {margin: {l: 55, r: 10, t: 28, b: 40}, hovermode: 'closest', hoverdistance: -1, dragmode: 'zoom',
    title: {text: 'equilibria: theta_ov vs ' + param, font: {size: 13}},
    xaxis: {title: {text: param + ' (' + unit + ')'}, zeroline: true, range: r.x}, yaxis: {title: {text: 'theta_ov (deg)'}, range: r.y},
    legend: {font: {size: 10}, orientation: 'v'}, shapes: shapes, annotations: ann, showlegend: true};
  Plotly.react(diag, traces, diagLayout, {displaylogo: false, responsive: true, doubleClick: false});
  placeCursors();
}
// axis ranges: [lo, hi] padded so that no point sits on a plot's edge (plotly's autorange of
// lines pads nothing, and a point on the edge cannot be hovered)
var ranges = {}, rangeMode = 'folds';
function pad(lo, hi, f){ var d = hi - lo; if (!(d > 0)) d = Math.max(Math.abs(lo), 1) * 0.1; return [lo - f * d, hi + f * d]; }
function zoomX(pts, whole){
  var xs = pts.map(function(p){ return p[0]; }), lo = Math.min.apply(null, xs), hi = Math.max.apply(null, xs);
  var r = pad(lo, hi, 0.15);
  return [Math.max(r[0], whole[0]), Math.min(r[1], whole[1])];
}
function box(pts, xr){
  var xs = [], ys = [];
  pts.forEach(function(p){ if (!xr || (p[0] >= xr[0] && p[0] <= xr[1])){ xs.push(p[0]); ys.push(p[1]); } });
  if (D.stop_angle !== null) ys.push(D.stop_angle * R2D);
  if (!xs.length) return {x: null, y: null};
  return {x: xr || pad(Math.min.apply(null, xs), Math.max.apply(null, xs), 0.04),
          y: pad(Math.min.apply(null, ys), Math.max.apply(null, ys), 0.05)};
}
var rangeBtn = document.getElementById('mlg-range');
function setRange(m){
  rangeMode = m; var r = ranges[m] || ranges.whole;
  if (rangeBtn) rangeBtn.textContent = m === 'folds' ? 'whole branches' : 'zoom to the folds';
  if (r && r.x) Plotly.relayout(diag, {'xaxis.range': r.x, 'yaxis.range': r.y});
}
if (rangeBtn) rangeBtn.onclick = function(){ setRange(rangeMode === 'folds' ? 'whole' : 'folds'); };
// (plotly's double-click resets the axes: two quick clicks on two points did that; the
// "whole branches" button and the modebar's home button reset the view instead)
var lociMembers = B.map(function(b, k){ return k; }).filter(function(k){ return B[k].meta.kind === 'folds'; });
function drawLoci(){
  if (!lociMembers.length) return;
  var traces = [];
  lociMembers.forEach(function(k, j){
    var b = B[k], col = PAL[(j + 3) % PAL.length], x1 = [], x2 = [], y = [], cd = [];
    for (var i = 0; i < b.meta.n; i++){ x1.push(b.M[i] / 1e3); x2.push(b.th[i] * R2D); y.push(b.F[i] / 1e3); cd.push([k, i]); }
    traces.push({x: x1, y: y, customdata: cd, type: 'scatter', mode: 'lines', name: b.meta.label, line: {color: col}, xaxis: 'x', yaxis: 'y',
      hovertemplate: b.meta.label + '<br>M_act = %{x:.3f} kN·m<br>F_u = %{y:.3f} kN<extra></extra>'});
    traces.push({x: x2, y: y, customdata: cd, type: 'scatter', mode: 'lines', name: b.meta.label, showlegend: false, line: {color: col}, xaxis: 'x2', yaxis: 'y',
      hovertemplate: b.meta.label + '<br>theta_ov = %{x:.2f} deg<br>F_u = %{y:.3f} kN<extra></extra>'});
    b.meta.special.filter(function(s){ return s.label === 'CP'; }).forEach(function(sp){
      [['x', x1], ['x2', x2]].forEach(function(ax){
        traces.push({x: [ax[1][sp.index]], y: [y[sp.index]], customdata: [[k, sp.index]], xaxis: ax[0], yaxis: 'y', type: 'scatter', mode: 'markers+text',
          marker: {symbol: 'star', size: 13, color: col, line: {color: '#000', width: 1}}, text: ['cusp'], textposition: 'top center', showlegend: false,
          hovertemplate: 'cusp of ' + b.meta.label + '<br>F_u = %{y:.3f} kN<extra></extra>'});
      });
    });
  });
  var ext = function(key){ var v = []; traces.forEach(function(t){ if ((t.xaxis || 'x') === key) v = v.concat(t.x.filter(isFinite)); }); return v; };
  var ys = [].concat.apply([], traces.map(function(t){ return t.y.filter(isFinite); }));
  var rx = ext('x'), rx2 = ext('x2');
  Plotly.react(loci, traces, {margin: {l: 55, r: 10, t: 28, b: 40}, hovermode: 'closest', hoverdistance: -1,
    title: {text: 'fold loci (F_u against M_act and theta_ov)', font: {size: 13}}, showlegend: true, legend: {font: {size: 10}},
    xaxis: {domain: [0, 0.47], title: {text: 'M_act (kN·m)'}, range: pad(Math.min.apply(null, rx), Math.max.apply(null, rx), 0.05)},
    xaxis2: {domain: [0.53, 1], title: {text: 'theta_ov (deg)'}, anchor: 'y', range: pad(Math.min.apply(null, rx2), Math.max.apply(null, rx2), 0.05)},
    yaxis: {title: {text: 'F_u (kN)'}, range: [Math.min.apply(null, ys) - 0.06 * (Math.max.apply(null, ys) - Math.min.apply(null, ys)),
                                              Math.max.apply(null, ys) + 0.16 * (Math.max.apply(null, ys) - Math.min.apply(null, ys))]}}, {displaylogo: false, responsive: true, doubleClick: false});
  placeCursors();
}
// ---- the shown point's marker: positioned over the plots, never a redraw (see .mlg-cursor)
var cursorAt = {diagram: null, x: null, x2: null};
var cursorEl = {diagram: document.getElementById('mlg-cursor-diagram'), x: document.getElementById('mlg-cursor-loci-x'),
                x2: document.getElementById('mlg-cursor-loci-x2')};
function placeOne(div, key, xname, at){
  var c = cursorEl[key], L = div._fullLayout;
  if (!c) return;
  if (!at || !L || !L[xname] || !L.yaxis){ c.style.display = 'none'; return; }
  var xa = L[xname], ya = L.yaxis, px = xa.l2p(at[0]), py = ya.l2p(at[1]);
  if (!isFinite(px) || !isFinite(py) || px < 0 || px > xa._length || py < 0 || py > ya._length){ c.style.display = 'none'; return; }
  c.style.left = (xa._offset + px) + 'px'; c.style.top = (ya._offset + py) + 'px'; c.style.display = 'block';
}
function placeCursors(){
  placeOne(diag, 'diagram', 'xaxis', cursorAt.diagram);
  placeOne(loci, 'x', 'xaxis', cursorAt.x);
  placeOne(loci, 'x2', 'xaxis2', cursorAt.x2);
}
function cursor(b, i){
  var on = b.meta.kind !== 'folds' && b.meta.parameter === drawnParam, lo = b.meta.kind === 'folds';
  cursorAt.diagram = on ? [xOf(b, i), b.th[i] * R2D] : null;
  cursorAt.x = lo ? [b.M[i] / 1e3, b.F[i] / 1e3] : null;
  cursorAt.x2 = lo ? [b.th[i] * R2D, b.F[i] / 1e3] : null;
  placeCursors();
}
function hook(div){
  div.on('plotly_click', function(ev){ var p = ev.points && ev.points[0]; if (p && p.customdata){ stopPlay(); show(p.customdata[0], p.customdata[1]); } });
  // hover shows the point (and pauses the cycle, which the "cycle" button plays again);
  // leaving it shows the selected point again.  Nothing here redraws a plot.
  div.on('plotly_hover', function(ev){ var p = ev.points && ev.points[0]; if (p && p.customdata && !timer) show(p.customdata[0], p.customdata[1], true); });
  div.on('plotly_unhover', function(){ if (!timer && mode === 'branch') show(cur.b, cur.i); });
  div.on('plotly_relayout', placeCursors); div.on('plotly_afterplot', placeCursors);
}
var first = B.findIndex(function(b){ return b.meta.kind !== 'folds'; }); if (first < 0) first = 0;
// no fold loci: the diagram takes the whole side panel (it left half of it empty)
if (!lociMembers.length){ loci.parentNode.style.display = 'none'; diag.style.height = 'calc(100vh - 76px)'; }
drawDiagram(B[first].meta.kind === 'folds' ? D.names.M : B[first].meta.parameter);
drawLoci();
hook(diag); if (lociMembers.length) hook(loci);
// ---- the cycle: the overlay follows the animation while it plays
var shownFrame = -1;
function frameAt(t){ return Math.max(0, Math.min(D.frames.length - 1, Math.floor(t * D.fps + 1e-6))); }
function showFrame(i){
  var f = D.frames[i];
  ['theta1','theta_ov','retraction_moment','unlock_force','label'].forEach(function(k){ el[k].textContent = f[k]; });
  el['stability'].textContent = 'n/a (cycle)'; el['tension'].textContent = 'n/a'; el['stop_reaction'].textContent = 'n/a';
  el['frame'].textContent = 'cycle frame ' + (i + 1) + '/' + D.frames.length; el['branch-label'].textContent = 'retraction/extension cycle';
  shownFrame = i;
  cursorAt.diagram = drawnParam === D.names.M ? [f.M / 1e3, f.theta_ov_rad * R2D] : null;
  cursorAt.x = cursorAt.x2 = null;
  placeCursors();
}
function tick(){
  if (mode === 'cycle' && viewer.animator){ var i = frameAt(viewer.animator.time || 0); if (i !== shownFrame) showFrame(i); }
  requestAnimationFrame(tick);
}
window.mlg = {
  branches: function(){ return B.map(function(b){ return {id: b.meta.id, label: b.meta.label, parameter: b.meta.parameter, n: b.meta.n,
    group: b.meta.group, special: b.meta.special.map(function(s){ return {label: s.label, index: s.index}; })}; }); },
  show: function(id, index){ stopPlay(); return show(id, index); },
  current: function(){ return {id: B[cur.b].meta.id, index: cur.i, mode: mode}; },
  // the point the gear is in now (the hovered one while hovering; null while the cycle plays)
  shown: function(){ return mode === 'cycle' || !shownPoint ? null : {id: B[shownPoint.b].meta.id, index: shownPoint.i}; },
  playCycle: playCycle, play: play, stop: function(){ stopPlay(); stopCycle(); },
  frames: function(){ return D.frames; }, shownFrame: function(){ return shownFrame; },
  ready: false
};
if (D.frames.length){ cur = {b: first, i: pos(B[first], 0)}; sel.value = first; slider.max = B[first].meta.n - 1;
  slider.value = 0; showFrame(0); playCycle(); }
else toEnd(first, false);
tick();
// ready means the gear is drawn too: meshcat's loop renders it at the browser's first frame, which
// mostly comes while plotly.js is being parsed; if none has come yet, it is rendered here
if (!viewer.renderer.info.render.frame) viewer.render();
window.mlg.ready = true;
})();
