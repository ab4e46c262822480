// app.js - impactd's live view (see index.html).
//
// The state comes from GET /api/status, each hit from GET /api/hit?index=N,
// and what happens from the event stream /api/events (the lines impactctl
// watch gets): a hit adds a row and is shown, an override updates its row,
// a stored or discarded session updates the header. The level of every
// channel (the session's, or the idle device's) comes 10 times a second
// from /api/level/events. Nothing polls. The actions (start with the
// session's settings, stop, abort, accept, reject) send the token the
// page's address carries (impactctl web prints it). With ?snapshot the
// page shows the state once and follows nothing (a screenshot, a report,
// a headless browser).
"use strict";

const query = new URLSearchParams(location.search);
const token = query.get("token");
const snapshot = query.has("snapshot");	// render the state once, do not follow the events
const $ = (id) => document.getElementById(id);
const colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
		 "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
let shown = 0;			// the hit on screen
let rows = 0;			// hits in the list
let charts = [];
let scope = null;		// the level's chart, kept: each snapshot only replaces its data
let scopeKey = "";

async function api(path, post) {
	// an action's answer is JSON too: a refusal (409) carries the daemon's message
	const opts = post ? { method: "POST", headers: token ? { "X-Impactd-Token": token } : {} } : {};
	const r = await fetch("/api/" + path, opts);
	const j = await r.json();
	if (!j.ok)
		throw new Error(j.error || r.statusText);
	return j;
}

function say(e) {
	$("error").textContent = e ? String(e.message || e) : "";
}

// The header, as impactctl status prints it; the rows of hits not listed yet.
async function status() {
	const s = await api("status");
	$("state").textContent = s.state;
	$("device").textContent = s.device.driver + ": " + s.device.channels.join(", ") + " at " +
		s.device.sample_rate + " Hz" + (s.device.gaps ? "; " + s.device.gaps +
		" gap(s) in the stream (hits across one are data_gap)" : "") + (s.device.overruns ?
		"; " + s.device.overruns + " overrun(s), " + s.device.overrun_frames + " frames dropped" : "");
	$("state").classList.toggle("lost", s.state === "device_lost" || s.state === "device_incompatible");
	if ($("trigger_channel").options.length === 1)
		s.device.channels.forEach((c) => $("trigger_channel").add(new Option(c, c)));
	$("start").disabled = !token || !!s.session;
	$("stop").disabled = $("abort").disabled = !token || !s.session;
	if (!s.session) {
		$("session").textContent = "no session";
		$("progress").textContent = s.last_run ? "last stored run " + s.last_run : "";
		return;
	}
	$("session").textContent = "wheel " + s.session.wheel;
	$("progress").textContent = s.session.accepted + "/" +
		(s.session.target ? s.session.target : "all") + " accepted, " + s.session.rejected +
		" rejected";
	for (let i = rows + 1; i <= s.session.accepted + s.session.rejected; i++)
		await row(i);
}

// Hit i's row: its time and verdict; a click shows it.
async function row(i) {
	const h = await api("hit?index=" + i);
	let tr = document.querySelector('tr.hit[data-index="' + i + '"]');

	if (!tr) {
		tr = document.createElement("tr");
		tr.className = "hit";
		tr.dataset.index = i;
		tr.innerHTML = "<td></td><td></td><td class=\"verdict\"></td>";
		tr.onclick = () => show(i).catch(say);
		$("hits").appendChild(tr);
		rows = Math.max(rows, i);
	}
	tr.cells[0].textContent = i;
	tr.cells[1].textContent = h.time_s.toFixed(4);
	tr.cells[2].textContent = h.verdict;
	tr.classList.toggle("rejected", h.verdict !== "accepted");
	return h;
}

// A chart in el. marks: vertical lines [{ x, colour, dash }] drawn over the plot (the
// model's frequencies, the usable band); a series with points: true is drawn as markers.
function chart(el, title, x, series, xlabel, ylabel, log, marks) {
	const opts = {
		title: title, width: Math.max(400, el.clientWidth || 800), height: 260,
		scales: { x: { time: false }, y: log ? { distr: 3 } : {} },
		axes: [{ label: xlabel }, { label: ylabel }],
		series: [{}].concat(series.map((s) => (s.points ?
			{ label: s.label, stroke: s.colour, width: 0, points: { show: true, size: 7, fill: s.colour } } :
			{ label: s.label, stroke: s.colour, dash: s.dash, width: 1 }))),
		hooks: { draw: [(u) => (marks || []).forEach((m) => {
			const px = u.valToPos(m.x, "x", true), ctx = u.ctx;

			ctx.save();
			ctx.strokeStyle = m.colour;
			ctx.setLineDash(m.dash || []);
			ctx.beginPath();
			ctx.moveTo(px, u.bbox.top);
			ctx.lineTo(px, u.bbox.top + u.bbox.height);
			ctx.stroke();
			ctx.restore();
		})] },
	};
	const el2 = document.createElement("div");

	el.appendChild(el2);
	charts.push(new uPlot(opts, [x].concat(series.map((s) => s.data)), el2));
}

// The markers of a channel's peaks (or antiresonances) on curve y [n buckets up to fmax].
function markers(peaks, kind, y, n, fmax) {
	const m = y.map(() => null);

	peaks.filter((p) => p.kind === kind).forEach((p) => {
		const b = Math.min(n - 1, Math.floor(p.frequency_hz / fmax * n));

		m[b] = y[b];
	});
	return m;
}

// The model's frequencies as dashed lines: radial dark, axial grey.
function predictionMarks(h) {
	return h.predictions.filter((p) => p.frequency_hz <= h.fmax).map((p) =>
		({ x: p.frequency_hz, colour: p.direction === "axial" ? "#999" : "#444", dash: [2, 3] }));
}

// Hit i on screen: every channel's envelope, its spectrum over the average with the
// average's peaks and the model's frequencies; with a hammer the H1, the coherence and
// the force spectrum with its usable band.
async function show(i) {
	const h = await row(i);
	const n = h.points, dt = h.block / h.rate / n, t0 = h.pretrigger / h.rate;
	const t = [], f = [], sig = [], spec = [], frf = [], coh = [], force = [];
	const pos = (v) => (v > 0 ? v : null);
	const hammer = h.force_channel !== null;
	const band = h.usable_band_hz;
	let list = [];

	charts.forEach((c) => c.destroy());
	charts = [];
	["signal", "spectrum", "frf", "coherence", "force"].forEach((id) => ($(id).innerHTML = ""));
	shown = i;
	document.querySelectorAll("tr.hit").forEach((tr) =>
		tr.classList.toggle("selected", Number(tr.dataset.index) === i));
	$("detail").textContent = "hit " + i + " at " + h.time_s.toFixed(4) + " s: " + h.verdict +
		(h.second_hit_ms !== null ? "; second impact " + h.second_hit_ms.toFixed(2) +
		 " ms after, ratio " + h.double_hit_ratio.toFixed(3) : "");
	for (let b = 0; b < n; b++) {
		t.push(1e3 * ((b + 0.5) * dt - t0));
		f.push((b + 0.5) * h.fmax / n);
	}
	$("peaks").innerHTML = "";
	h.channels.forEach((c, k) => {
		const colour = colours[k % colours.length], p = document.createElement("div");
		const frac = c.peak_fraction === null ? 0 : c.peak_fraction;
		const isForce = c.name === h.force_channel;
		const avg = c.average.map(pos), to = isForce ? force : spec;

		sig.push({ label: c.name + " min", colour: colour, data: c.min });
		sig.push({ label: c.name + " max", colour: colour, data: c.max });
		to.push({ label: c.name, colour: colour, data: c.spectrum.map(pos) });
		to.push({ label: c.name + " average", colour: colour, dash: [4, 4], data: avg });
		if (!isForce && hammer) {
			const mag = c.h1.map(pos);

			frf.push({ label: c.name + " |H1|", colour: colour, data: mag });
			frf.push({ label: c.name + " peaks", colour: colour, points: true,
				   data: markers(c.peaks, "peak", mag, n, h.fmax) });
			coh.push({ label: c.name, colour: colour, data: c.coherence });
		} else if (!isForce && c.peaks.length) {
			spec.push({ label: c.name + " peaks", colour: colour, points: true,
				    data: markers(c.peaks, "peak", avg, n, h.fmax) });
		}
		list = list.concat(c.peaks.filter((q) => q.kind === "peak").map((q) =>
			c.name + " " + q.frequency_hz.toFixed(2) + " Hz" +
			(q.damping_ratio !== null ? " (\u03b6 " + (100 * q.damping_ratio).toFixed(2) + " %)" : "") +
			(band !== null && q.frequency_hz > band ? " beyond the usable band" : "")));
		p.className = "peak";
		p.innerHTML = c.name + " <span class=\"bar" + (frac >= 0.99 ? " over" : "") +
			"\" style=\"width:" + (100 * Math.min(frac, 1)).toFixed(0) + "px\"></span> " +
			(100 * frac).toFixed(1) + " % of full scale";
		$("peaks").appendChild(p);
	});
	const marks = predictionMarks(h);
	const bandMark = band !== null ? [{ x: band, colour: "#c33", dash: [6, 3] }] : [];

	chart($("signal"), "signal (min and max of each bucket)", t, sig, "ms from the trigger", "", false);
	chart($("spectrum"), "spectrum and running average" + (hammer ? "" :
	      ", its peaks, the model's frequencies (dashed)"), f, spec, "Hz",
	      spec.length ? h.channels.find((c) => c.name !== h.force_channel).unit : "", true,
	      hammer ? [] : marks);
	if (hammer) {
		chart($("frf"), "H1 of the running average, its peaks, the model's frequencies (dashed)",
		      f, frf, "Hz", "(m/s²)/N", true, marks.concat(bandMark));
		chart($("coherence"), "coherence", f, coh, "Hz", "", false, bandMark);
		chart($("force"), "force spectrum: usable band " + (band !== null ? "to " + band.toFixed(0) +
		      " Hz (10 dB down)" : "beyond fmax"), f, force, "Hz", "N/Hz", true, bandMark);
	}
	$("average-peaks").textContent = list.length ? "peaks of the average: " + list.join("; ") : "";
	// a clipped or cut record is refused by the daemon: not offered (its reason is on screen)
	$("accept").disabled = h.verdict === "accepted" || !token ||
		["overload", "truncated", "data_gap", "conversion_changed", "not_used"].includes(h.verdict);
	$("reject").disabled = h.verdict !== "accepted" || !token;
}

async function act(what) {
	say(null);
	await api(what + "?index=" + shown, true);
	await show(shown);
	await status();
}

function listen() {
	const es = new EventSource("/api/events");

	es.onmessage = (m) => {
		const ev = JSON.parse(m.data);

		if (ev.event === "hit")
			status().then(() => show(ev.index)).catch(say);
		else if (ev.event === "override")
			row(ev.index).then(() => (ev.index === shown ? show(shown) : null))
				.then(status).catch(say);
		else
			status().catch(say);
	};
}

// The level: each channel's last second (min and max per bucket), its peak,
// and the trigger level on the trigger channel, to set the trigger against.
function level(l) {
	const n = l.points, dt = n ? l.seconds / n : 0, t = [], data = [], series = [];
	const key = l.channels.map((c) => c.name).join(",") + "/" + n;

	for (let b = 0; b < n; b++)
		t.push((b + 1 - n) * dt);
	$("levels").innerHTML = "";
	l.channels.forEach((c, k) => {
		const colour = colours[k % colours.length], p = document.createElement("span");

		const pct = (v) => 100 * v / c.full_scale;	/* every channel on one scale */

		series.push({ label: c.name + " min", stroke: colour, width: 1, points: { show: false } });
		series.push({ label: c.name + " max", stroke: colour, width: 1, points: { show: false } });
		data.push(c.min.map(pct), c.max.map(pct));
		p.className = "peak";
		p.dataset.channel = c.name;
		p.innerHTML = c.name + " <span class=\"bar" + (c.peak_fraction >= 0.99 ? " over" : "") +
			"\" style=\"width:" + (100 * Math.min(c.peak_fraction, 1)).toFixed(0) + "px\"></span> peak " +
			c.peak.toPrecision(4) + " " + c.unit + ", " + (100 * c.peak_fraction).toFixed(1) +
			" % of full scale";
		$("levels").appendChild(p);
	});
	const trig = l.channels.find((c) => c.name === l.trigger.channel);

	series.push({ label: "trigger level (" + l.trigger.channel + ", " + l.trigger.level + " " +
		      (trig ? trig.unit : "") + ")", stroke: "#000", dash: [6, 4], width: 1,
		      points: { show: false } });
	data.push(t.map(() => (trig ? 100 * l.trigger.level / trig.full_scale : null)));
	$("level").dataset.source = l.source;
	$("level").dataset.points = n;
	if (!$("trigger_level").value)
		$("trigger_level").placeholder = String(l.trigger.level);
	if (scope && scopeKey === key) {
		scope.setData([t].concat(data));
		return;
	}
	if (scope)
		scope.destroy();
	scopeKey = key;
	scope = new uPlot({
		title: "level, last second (" + l.source + ")", height: 200,
		width: Math.max(400, $("scope").clientWidth || 800),
		scales: { x: { time: false } }, axes: [{ label: "s" }, { label: "% of full scale" }],
		series: [{}].concat(series),
	}, [t].concat(data), $("scope"));
}

function followLevel() {
	const es = new EventSource("/api/level/events");

	es.onmessage = (m) => {
		const l = JSON.parse(m.data);

		if (l.ok)
			level(l);
		else
			$("levels").textContent = l.error;
	};
}

// start's query: the wheel and every setting given; an empty field is the configuration's.
function startQuery() {
	const keys = ["wheel", "operator", "notes", "trigger_channel", "trigger_level", "pretrigger",
		      "window", "block", "averages"];

	return keys.filter((k) => $(k).value.trim() !== "")
		.map((k) => k + "=" + encodeURIComponent($(k).value.trim())).join("&");
}

async function control(what) {
	say(null);
	await api(what === "start" ? "start?" + startQuery() : what, true);
	await status();
}

["start", "stop", "abort"].forEach((w) => ($(w).onclick = () => control(w).catch(say)));
$("accept").onclick = () => act("accept").catch(say);
$("reject").onclick = () => act("reject").catch(say);
status().then(() => (rows ? show(rows) : null)).catch(say).finally(() => (snapshot ? null : listen()));
if (snapshot)
	api("level").then(level).catch((e) => ($("levels").textContent = String(e.message || e)));
else
	followLevel();
