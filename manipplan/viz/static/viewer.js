// manipplan HTML viewer (BSD-3-Clause). Reads the JSON in #mp-data, animates the robot with
// three.js (window.THREE, inlined before this script), and moves the time cursor of the SVG plots.
// Status for tests and for people: <html data-mp-state="rendered|no-webgl|error"
// data-mp-meshes="N" data-mp-fg="fraction of non-background pixels of the first frame">.
(function () {
  "use strict";
  var root = document.documentElement;
  var D = JSON.parse(document.getElementById("mp-data").textContent);
  function $(id) { return document.getElementById(id); }
  function bytes(s) {
    var b = atob(s), u = new Uint8Array(b.length);
    for (var i = 0; i < b.length; i++) u[i] = b.charCodeAt(i);
    return u.buffer;
  }
  var T = D.duration, NF = D.nframes, NS = D.nslots;
  var frames = new Float32Array(bytes(D.frames));
  var tip = new Float32Array(bytes(D.tip));
  var t = 0, playing = T > 0, speed = 1, looping = true, hold = 0;
  var m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(location.hash || "");
  if (m) { t = Math.min(Math.max(parseFloat(m[1]) || 0, 0), T); playing = false; }

  // ------------------------------------------------------------------ controls and plots
  var slider = $("mp-slider"), btn = $("mp-play"), label = $("mp-time");
  var plots = Array.prototype.slice.call(document.querySelectorAll("svg.plot"));
  function fmt(x) { return x.toFixed(3); }
  function syncUi() {
    label.textContent = "t = " + fmt(t) + " s / " + fmt(T) + " s";
    if (document.activeElement !== slider) slider.value = T > 0 ? Math.round(1000 * t / T) : 0;
    btn.textContent = playing ? "❚❚" : "▶";
    for (var i = 0; i < plots.length; i++) {
      var p = plots[i], x0 = +p.dataset.x0, x1 = +p.dataset.x1, t1 = +p.dataset.t1;
      var c = p.querySelector("line.cur");
      if (!c) continue;
      var x = x0 + (x1 - x0) * Math.min(t / (t1 || 1), 1);
      c.setAttribute("x1", x.toFixed(1)); c.setAttribute("x2", x.toFixed(1));
    }
  }
  function seek(v) { t = Math.min(Math.max(v, 0), T); hold = 0; dirty = true; syncUi(); }
  slider.addEventListener("input", function () { playing = false; seek(T * slider.value / 1000); });
  btn.addEventListener("click", function () {
    if (!playing && t >= T) t = 0;
    playing = !playing && T > 0; dirty = true; syncUi();
  });
  $("mp-speed").addEventListener("change", function (e) { speed = parseFloat(e.target.value) || 1; });
  $("mp-loop").addEventListener("change", function (e) { looping = e.target.checked; });
  document.addEventListener("keydown", function (e) {
    if (e.target && /INPUT|SELECT|TEXTAREA/.test(e.target.tagName) && e.target !== slider) return;
    if (e.key === " ") { e.preventDefault(); btn.click(); }
    else if (e.key === "ArrowRight" && e.target !== slider) { playing = false; seek(t + 1 / 30); }
    else if (e.key === "ArrowLeft" && e.target !== slider) { playing = false; seek(t - 1 / 30); }
  });
  plots.forEach(function (p) {
    p.addEventListener("click", function (e) {
      var r = p.getBoundingClientRect(), vb = p.viewBox.baseVal;
      var x = (e.clientX - r.left) * vb.width / r.width;
      var x0 = +p.dataset.x0, x1 = +p.dataset.x1, t1 = +p.dataset.t1;
      playing = false; seek(t1 * (x - x0) / (x1 - x0));
    });
  });
  var jumps = $("mp-jumps");
  (D.events || []).forEach(function (ev) {
    var b = document.createElement("button");
    b.type = "button"; b.textContent = "→ " + ev.label + " (t = " + ev.t.toFixed(2) + " s)";
    b.addEventListener("click", function () { playing = false; seek(ev.t); });
    jumps.appendChild(b);
  });
  (D.notes || []).forEach(function (n) {
    var s = document.createElement("span"); s.className = "note"; s.textContent = n; jumps.appendChild(s);
  });

  // ------------------------------------------------------------------ 3D view
  var dirty = true, view = null;
  var host = $("mp-view"), msg = $("mp-view-msg");
  try {
    view = init3d();
    msg.style.display = "none";
  } catch (err) {
    msg.textContent = "3D view unavailable (" + (err && err.message ? err.message : err) + "); the plots below still work.";
    root.dataset.mpState = /webgl/i.test(String(err && err.message)) ? "no-webgl" : "error";
    root.dataset.mpError = String(err && err.message ? err.message : err);
  }

  function init3d() {
    if (typeof THREE === "undefined") throw new Error("three.js is not embedded in this file");
    var renderer = new THREE.WebGLRenderer({ antialias: true });
    renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    host.appendChild(renderer.domElement);
    var scene = new THREE.Scene();
    var BG = 0xf3f4f6;
    scene.background = new THREE.Color(BG);
    var camera = new THREE.PerspectiveCamera(40, 1, 0.01, 200);
    camera.up.set(0, 0, 1);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x707070, 1.6));
    var head = new THREE.DirectionalLight(0xffffff, 1.6);
    head.position.set(0.3, -0.2, 1);
    camera.add(head);
    var sun = new THREE.DirectionalLight(0xffffff, 0.9);
    sun.position.set(1, -1, 3);
    scene.add(sun);
    scene.add(camera);

    var V = D.view, c = V.center, R = V.radius;
    var gsize = Math.max(1, Math.ceil(3 * R));
    var grid = new THREE.GridHelper(gsize, gsize * 10, 0xb8bcc4, 0xdde0e5);
    grid.rotation.x = Math.PI / 2;
    grid.position.set(Math.round(c[0] * 10) / 10, Math.round(c[1] * 10) / 10, V.floor - 0.0005);
    scene.add(grid);
    scene.add(new THREE.AxesHelper(0.15));

    function geometryOf(s) {
      var g;
      switch (s.kind) {
        case "box": g = new THREE.BoxGeometry(s.size[0], s.size[1], s.size[2]); break;
        case "sphere": g = new THREE.SphereGeometry(s.radius, 32, 16); break;
        case "ellipsoid": g = new THREE.SphereGeometry(1, 32, 16); g.scale(s.radii[0], s.radii[1], s.radii[2]); break;
        case "cylinder": g = new THREE.CylinderGeometry(s.radius, s.radius, s.length, 32); g.rotateX(Math.PI / 2); break;
        case "cone": g = new THREE.ConeGeometry(s.radius, s.length, 32); g.rotateX(Math.PI / 2); break;
        case "capsule": g = new THREE.CapsuleGeometry(s.radius, s.length, 8, 24); g.rotateX(Math.PI / 2); break;
        case "mesh": {
          g = new THREE.BufferGeometry();
          g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(bytes(s.v)), 3));
          var idx = s.index === "u16" ? new Uint16Array(bytes(s.f)) : new Uint32Array(bytes(s.f));
          g.setIndex(new THREE.BufferAttribute(idx, 1));
          g.computeVertexNormals();
          break;
        }
        default: return null;
      }
      return g;
    }
    var moving = [], nMeshes = 0;
    D.geoms.forEach(function (G) {
      var g = geometryOf(G.shape);
      if (!g) return;
      var mesh = G.shape.kind === "mesh";
      var mat = new THREE.MeshStandardMaterial({
        color: new THREE.Color(G.color), roughness: 0.75, metalness: 0.05, flatShading: mesh,
        side: mesh ? THREE.DoubleSide : THREE.FrontSide,
        transparent: G.opacity < 1, opacity: G.opacity
      });
      var obj = new THREE.Mesh(g, mat);
      obj.name = G.name;
      if (G.group === "obstacle") {
        var e = new THREE.LineSegments(new THREE.EdgesGeometry(g, 25),
          new THREE.LineBasicMaterial({ color: 0x4a5d7a, transparent: true, opacity: 0.6 }));
        obj.add(e);
      }
      if (G.slot >= 0) moving.push([obj, G.slot]);
      else if (G.pose) {
        obj.position.set(G.pose[0], G.pose[1], G.pose[2]);
        obj.quaternion.set(G.pose[3], G.pose[4], G.pose[5], G.pose[6]);
      }
      scene.add(obj);
      nMeshes++;
    });
    // tool-tip path, start (green) and goal (red) markers
    if (NF > 1) {
      var pg = new THREE.BufferGeometry();
      pg.setAttribute("position", new THREE.BufferAttribute(tip, 3));
      scene.add(new THREE.Line(pg, new THREE.LineBasicMaterial({ color: 0x2a7ae2 })));
    }
    var dotR = Math.max(0.006, 0.012 * R);
    (NF > 1 ? [[0, 0x2ca02c], [NF - 1, 0xd62728]] : [[0, 0x2ca02c]]).forEach(function (it) {
      var s = new THREE.Mesh(new THREE.SphereGeometry(dotR, 16, 8), new THREE.MeshBasicMaterial({ color: it[1] }));
      s.position.set(tip[3 * it[0]], tip[3 * it[0] + 1], tip[3 * it[0] + 2]);
      scene.add(s);
    });

    // orbit controls: drag rotates about the target, right/shift-drag pans, wheel zooms
    var home = { az: Math.atan2(-1.3, 1.0), el: 0.45, dist: R / Math.sin(camera.fov * Math.PI / 360) * 0.9,
                 target: new THREE.Vector3(c[0], c[1], c[2]) };
    var cam = { az: home.az, el: home.el, dist: home.dist, target: home.target.clone() };
    function placeCamera() {
      var ce = Math.cos(cam.el);
      camera.position.set(cam.target.x + cam.dist * ce * Math.cos(cam.az),
                          cam.target.y + cam.dist * ce * Math.sin(cam.az),
                          cam.target.z + cam.dist * Math.sin(cam.el));
      camera.lookAt(cam.target);
      camera.near = Math.max(0.001, cam.dist / 200); camera.far = cam.dist * 50 + 10;
      camera.updateProjectionMatrix();
      dirty = true;
    }
    var el = renderer.domElement, drag = null;
    el.addEventListener("contextmenu", function (e) { e.preventDefault(); });
    el.addEventListener("pointerdown", function (e) {
      drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.button === 1 || e.shiftKey };
      el.setPointerCapture(e.pointerId);
    });
    el.addEventListener("pointermove", function (e) {
      if (!drag) return;
      var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY;
      if (drag.pan) {
        var k = 2 * cam.dist * Math.tan(camera.fov * Math.PI / 360) / el.clientHeight;
        var right = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 0);
        var up = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 1);
        cam.target.addScaledVector(right, -dx * k).addScaledVector(up, dy * k);
      } else {
        cam.az -= dx * 0.008;
        cam.el = Math.min(1.55, Math.max(-1.55, cam.el + dy * 0.008));
      }
      placeCamera();
    });
    el.addEventListener("pointerup", function () { drag = null; });
    el.addEventListener("wheel", function (e) {
      e.preventDefault();
      cam.dist = Math.min(100, Math.max(0.02, cam.dist * Math.exp(e.deltaY * 0.001)));
      placeCamera();
    }, { passive: false });
    el.addEventListener("dblclick", function () {
      cam.az = home.az; cam.el = home.el; cam.dist = home.dist; cam.target.copy(home.target); placeCamera();
    });
    function resize() {
      var w = Math.max(1, host.clientWidth), h = Math.max(1, host.clientHeight);
      renderer.setSize(w, h);
      camera.aspect = w / h;
      placeCamera();
    }
    if (window.ResizeObserver) new ResizeObserver(resize).observe(host);
    window.addEventListener("resize", resize);
    resize();

    var qa = new THREE.Quaternion(), qb = new THREE.Quaternion();
    function pose(time) {
      var f = NF > 1 && T > 0 ? Math.min(time / T, 1) * (NF - 1) : 0;
      var i = Math.min(Math.floor(f), NF - 1), j = Math.min(i + 1, NF - 1), a = f - i;
      for (var n = 0; n < moving.length; n++) {
        var o = moving[n][0], s = moving[n][1];
        var A = (i * NS + s) * 7, B = (j * NS + s) * 7;
        o.position.set(frames[A] + a * (frames[B] - frames[A]), frames[A + 1] + a * (frames[B + 1] - frames[A + 1]),
                       frames[A + 2] + a * (frames[B + 2] - frames[A + 2]));
        qa.set(frames[A + 3], frames[A + 4], frames[A + 5], frames[A + 6]);
        qb.set(frames[B + 3], frames[B + 4], frames[B + 5], frames[B + 6]);
        o.quaternion.slerpQuaternions(qa, qb, a);
      }
    }
    var first = true;
    function render() {
      pose(t);
      renderer.render(scene, camera);
      if (first) {
        first = false;
        // one readback of the first frame: how much of the canvas is not background
        var gl = renderer.getContext(), w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
        var px = new Uint8Array(w * h * 4), fg = 0;
        gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
        var br = (BG >> 16) & 255, bgG = (BG >> 8) & 255, bb = BG & 255;  // the canvas holds sRGB
        for (var p = 0; p < px.length; p += 4) {
          if (Math.abs(px[p] - br) + Math.abs(px[p + 1] - bgG) + Math.abs(px[p + 2] - bb) > 24) fg++;
        }
        var r = el.getBoundingClientRect();
        root.dataset.mpFg = (fg / (w * h)).toFixed(4);
        root.dataset.mpCanvas = [r.left, r.top, r.width, r.height].map(Math.round).join(",");
        root.dataset.mpMeshes = String(nMeshes);
        root.dataset.mpWebgl = renderer.capabilities.isWebGL2 ? "2" : "1";
        root.dataset.mpState = "rendered";
      }
    }
    return { render: render };
  }

  // ------------------------------------------------------------------ the loop
  var last = null;
  function frame(now) {
    if (last === null) last = now;
    var dt = Math.min((now - last) / 1000, 0.1);
    last = now;
    if (playing) {
      if (t >= T) {
        hold += dt;  // rest a moment at the goal before looping
        if (hold > 0.6) { if (looping) { t = 0; hold = 0; } else { playing = false; } }
      } else {
        t = Math.min(T, t + dt * speed);
      }
      dirty = true;
      syncUi();
    }
    if (view && dirty) { view.render(); dirty = false; }
    requestAnimationFrame(frame);
  }
  syncUi();
  if (view) { view.render(); dirty = false; }
  requestAnimationFrame(frame);
})();
