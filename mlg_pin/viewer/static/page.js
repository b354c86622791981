(function(){
  var data = JSON.parse(document.getElementById('mlg-frames').textContent);
  var ids = ['theta1','theta_ov','retraction_moment','unlock_force','label'];
  var el = {}; ids.forEach(function(k){ el[k] = document.getElementById('mlg-' + k); });
  var fr = document.getElementById('mlg-frame');
  var shown = -1;
  function frameAt(t){
    var i = Math.floor(t * data.fps + 1e-6);
    return Math.max(0, Math.min(data.frames.length - 1, i));
  }
  function show(i){
    var f = data.frames[i];
    ids.forEach(function(k){ el[k].textContent = f[k]; });
    fr.textContent = (i + 1) + '/' + data.frames.length;
    shown = i;
  }
  window.mlgOverlay = {data: data, frameAt: frameAt, show: show, shown: function(){ return shown; }};
  function tick(){
    var t = (window.viewer && viewer.animator) ? (viewer.animator.time || 0) : 0;
    var i = frameAt(t);
    if (i !== shown) show(i);
    requestAnimationFrame(tick);
  }
  tick();
})();
