// meshcat's WebGL renderer, made here rather than by meshcat.Viewer (which takes it as its third
// argument) to choose its antialiasing: a software WebGL (SwiftShader, llvmpipe) rasterises every
// frame on the CPU, and multisampled 4x a frame of the gear took 2.5x as long (346 against 138 ms
// rendered and rasterised, benchmarks/viewer_page.py under load).  So the renderer starts without
// antialiasing and, on a GPU, is made again with it (meshcat's own setting); asking a throwaway
// context first would cost a software WebGL a second context (20-120 ms).  The rest is meshcat's
// own setup (alpha, soft shadow maps, the canvas in the pane).
function mlgSoftwareWebGL(gl){
  var info = gl.getExtension('WEBGL_debug_renderer_info');
  var name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  return /swiftshader|llvmpipe|softpipe|software|basic render/i.test(name);
}
function mlgRenderer(pane){
  var THREE = MeshCat.THREE, r = new THREE.WebGLRenderer({antialias: false, alpha: true});
  if (!mlgSoftwareWebGL(r.getContext())){
    r.forceContextLoss(); r.dispose();
    r = new THREE.WebGLRenderer({antialias: true, alpha: true});
  }
  r.shadowMap.enabled = true; r.shadowMap.type = THREE.PCFSoftShadowMap;
  pane.appendChild(r.domElement);
  return r;
}
