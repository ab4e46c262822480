/*
 * schema.c - the store's SQL schema, version by version (see schema.h).
 */
#include "schema.h"

#include <stddef.h>

static const char schema_v1[] =
	"CREATE TABLE runs ("
	" id INTEGER PRIMARY KEY,"
	" parent_run_id INTEGER REFERENCES runs(id),"
	" wheel TEXT NOT NULL,"
	" started_at TEXT NOT NULL,"
	" source TEXT NOT NULL,"
	" source_sha256 TEXT,"
	" sample_rate REAL NOT NULL,"
	" block INTEGER NOT NULL,"
	" frames INTEGER NOT NULL,"
	" window TEXT NOT NULL,"
	" exp_decay_per_s REAL NOT NULL,"
	" force_window_s REAL NOT NULL,"
	" averages_target INTEGER NOT NULL,"
	" accepted INTEGER NOT NULL,"
	" rejected INTEGER NOT NULL,"
	" config TEXT NOT NULL,"
	" program_version TEXT NOT NULL) STRICT;"
	"CREATE INDEX runs_wheel ON runs(wheel, started_at);"
	"CREATE TABLE channels ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" position INTEGER NOT NULL,"
	" name TEXT NOT NULL,"
	" file_index INTEGER NOT NULL,"
	" kind TEXT NOT NULL CHECK (kind IN ('acceleration', 'force')),"
	" unit TEXT NOT NULL,"
	" sensitivity REAL NOT NULL,"
	" sensitivity_unit TEXT NOT NULL,"
	" noise_floor REAL,"
	" PRIMARY KEY (run_id, position),"
	" UNIQUE (run_id, name)) STRICT;"
	"CREATE TABLE hits ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" idx INTEGER NOT NULL,"
	" sample_index INTEGER NOT NULL,"
	" time_s REAL NOT NULL,"
	" status TEXT NOT NULL CHECK (status IN ('accepted', 'rejected')),"
	" reason TEXT,"
	" double_hit_ratio REAL,"
	" PRIMARY KEY (run_id, idx)) STRICT;"
	"CREATE TABLE hit_channels ("
	" run_id INTEGER NOT NULL,"
	" hit_idx INTEGER NOT NULL,"
	" position INTEGER NOT NULL,"
	" peak REAL NOT NULL,"
	" PRIMARY KEY (run_id, hit_idx, position),"
	" FOREIGN KEY (run_id, hit_idx) REFERENCES hits(run_id, idx) ON DELETE CASCADE) STRICT;"
	"CREATE TABLE spectra ("
	" id INTEGER PRIMARY KEY,"
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" channel TEXT NOT NULL,"
	" quantity TEXT NOT NULL,"
	" df_hz REAL NOT NULL,"
	" unit TEXT NOT NULL,"
	" UNIQUE (run_id, channel, quantity)) STRICT;"
	"CREATE TABLE spectrum_bins ("
	" spectrum_id INTEGER NOT NULL REFERENCES spectra(id) ON DELETE CASCADE,"
	" bin INTEGER NOT NULL,"
	" frequency_hz REAL NOT NULL,"
	" magnitude REAL NOT NULL,"
	" phase_deg REAL,"
	" coherence REAL,"
	" PRIMARY KEY (spectrum_id, frequency_hz)) STRICT, WITHOUT ROWID;"
	"CREATE INDEX spectra_quantity ON spectra(channel, quantity);"
	"CREATE VIEW spectrum_lines AS"
	" SELECT s.run_id, r.wheel, s.channel, s.quantity, b.frequency_hz, b.magnitude,"
	" b.phase_deg, b.coherence"
	" FROM spectrum_bins b JOIN spectra s ON s.id = b.spectrum_id JOIN runs r ON r.id = s.run_id;"
	"CREATE TABLE peaks ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" channel TEXT NOT NULL,"
	" kind TEXT NOT NULL CHECK (kind IN ('peak', 'antiresonance')),"
	" frequency_hz REAL NOT NULL,"
	" level_db REAL NOT NULL,"
	" damping_ratio REAL,"
	" coherence REAL,"
	" prominence_db REAL NOT NULL) STRICT;"
	"CREATE INDEX peaks_run ON peaks(run_id, channel, frequency_hz);";

/* Version 2: the wheel model's predictions, stored with every run. */
static const char schema_v2[] =
	"CREATE TABLE predictions ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" direction TEXT NOT NULL CHECK (direction IN ('radial', 'axial')),"
	" n INTEGER NOT NULL,"
	" model TEXT NOT NULL CHECK (model IN ('ring', 'ring_hub')),"
	" branch TEXT CHECK (branch IN ('bending', 'torsion')),"
	" frequency_hz REAL NOT NULL) STRICT;"
	"CREATE INDEX predictions_run ON predictions(run_id, direction, frequency_hz);";

/* Version 3: the analysts' views (docs/schema.md). */
static const char schema_v3[] =
	"CREATE VIEW peak_list AS"
	" SELECT p.run_id, r.wheel, p.channel, p.kind, p.frequency_hz, p.level_db, p.damping_ratio"
	" FROM peaks p JOIN runs r ON r.id = p.run_id;"
	"CREATE VIEW run_summary AS"
	" SELECT id AS run_id, wheel, started_at, source, sample_rate, block, window, accepted, rejected"
	" FROM runs;";

/* Version 4: the raw records of the hits, for reprocessing. */
static const char schema_v4[] =
	"CREATE TABLE hit_records ("
	" run_id INTEGER NOT NULL,"
	" hit_idx INTEGER NOT NULL,"
	" position INTEGER NOT NULL,"
	" start_frame INTEGER NOT NULL,"
	" samples BLOB NOT NULL,"
	" PRIMARY KEY (run_id, hit_idx, position),"
	" FOREIGN KEY (run_id, hit_idx) REFERENCES hits(run_id, idx) ON DELETE CASCADE) STRICT;";

/* Version 5: a measurement session's operator and notes (NULL for a replay). */
static const char schema_v5[] =
	"ALTER TABLE runs ADD COLUMN operator TEXT;"
	"ALTER TABLE runs ADD COLUMN notes TEXT;";

/*
 * Version 6: the discontinuities of a live stream (a lost device, a ring
 * overrun), the raw recording of a session, and the automatic verdict an
 * operator overrode (accept-last, reject-last).
 */
static const char schema_v6[] =
	"CREATE TABLE gaps ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" idx INTEGER NOT NULL,"
	" sample_index INTEGER NOT NULL,"
	" kind TEXT NOT NULL CHECK (kind IN ('device_lost', 'overrun')),"
	" PRIMARY KEY (run_id, idx)) STRICT;"
	"ALTER TABLE runs ADD COLUMN recording TEXT;"
	"ALTER TABLE hits ADD COLUMN overrode TEXT;";

/*
 * Version 7: what the double-hit test found for each hit: the second
 * impact's delay (the best candidate, flagged or not) and the statistic it
 * decided on (a double hit above 1).
 */
static const char schema_v7[] =
	"ALTER TABLE hits ADD COLUMN second_hit_ms REAL;"
	"ALTER TABLE hits ADD COLUMN double_hit_score REAL;";

/*
 * Version 8: the modes fitted to a run (fit.h): each mode's frequency,
 * damping and quality, its shape on every channel fitted (normalised: the
 * largest component 1 at phase 0), how well the model fits each channel,
 * and the stabilisation chart, every model order's poles with their status.
 */
static const char schema_v8[] =
	"CREATE TABLE modes ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" n INTEGER NOT NULL,"
	" frequency_hz REAL NOT NULL,"
	" damping_ratio REAL NOT NULL,"
	" stable_orders INTEGER NOT NULL,"
	" mpc REAL,"
	" source TEXT NOT NULL CHECK (source IN ('h1', 'spectra')),"
	" PRIMARY KEY (run_id, n)) STRICT;"
	"CREATE TABLE mode_shapes ("
	" run_id INTEGER NOT NULL,"
	" n INTEGER NOT NULL,"
	" channel TEXT NOT NULL,"
	" magnitude REAL NOT NULL,"
	" phase_deg REAL NOT NULL,"
	" PRIMARY KEY (run_id, n, channel),"
	" FOREIGN KEY (run_id, n) REFERENCES modes(run_id, n) ON DELETE CASCADE) STRICT;"
	"CREATE TABLE mode_fits ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" channel TEXT NOT NULL,"
	" fit REAL NOT NULL,"
	" PRIMARY KEY (run_id, channel)) STRICT;"
	"CREATE TABLE stability ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" model_order INTEGER NOT NULL,"
	" frequency_hz REAL NOT NULL,"
	" damping_ratio REAL NOT NULL,"
	" status TEXT NOT NULL CHECK (status IN ('new', 'frequency', 'damping', 'stable'))) STRICT;"
	"CREATE INDEX stability_run ON stability(run_id, model_order, frequency_hz);";

/*
 * Version 9: a hit's record is one blob for all its channels (recblob.h),
 * the device's counts in FLAC where the source had counts. The float32
 * rows of before are packed as they are (store_records.c).
 */
static const char schema_v9[] =
	"CREATE TABLE hit_records_v9 ("
	" run_id INTEGER NOT NULL,"
	" hit_idx INTEGER NOT NULL,"
	" start_frame INTEGER NOT NULL,"
	" data BLOB NOT NULL,"
	" PRIMARY KEY (run_id, hit_idx),"
	" FOREIGN KEY (run_id, hit_idx) REFERENCES hits(run_id, idx) ON DELETE CASCADE) STRICT;"
	"INSERT INTO hit_records_v9"
	" SELECT run_id, hit_idx, min(start_frame), impactd_pack_floats(position, samples)"
	" FROM hit_records GROUP BY run_id, hit_idx ORDER BY run_id, hit_idx;"
	"DROP TABLE hit_records;"
	"ALTER TABLE hit_records_v9 RENAME TO hit_records;";

/*
 * Version 10: a run says when it was stored as well as when its
 * measurement started (before, started_at was when it was stored: older
 * runs keep that time in both); and the changes made to a run after it
 * was stored (impactctl annotate), each with the value it replaced.
 */
static const char schema_v10[] =
	"ALTER TABLE runs ADD COLUMN stored_at TEXT;"
	"UPDATE runs SET stored_at = started_at;"
	"CREATE INDEX runs_stored ON runs(stored_at, id);"
	"CREATE TABLE run_edits ("
	" run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,"
	" at TEXT NOT NULL,"
	" field TEXT NOT NULL CHECK (field IN ('wheel', 'notes')),"
	" old_value TEXT,"
	" new_value TEXT) STRICT;"
	"CREATE INDEX run_edits_run ON run_edits(run_id, at);"
	"DROP VIEW run_summary;"
	"CREATE VIEW run_summary AS"
	" SELECT id AS run_id, wheel, started_at, source, sample_rate, block, window, accepted, rejected,"
	" stored_at FROM runs;";

/*
 * Version 11: every run's identity across stores, a UUID (version 4) made
 * when the run is created (older runs get one here), the key of a
 * workshop's central store; and the stand that measured it ([store]
 * stand; NULL for older runs: the stand that syncs them names them).
 */
static const char schema_v11[] =
	"ALTER TABLE runs ADD COLUMN uuid TEXT;"
	"ALTER TABLE runs ADD COLUMN stand TEXT;"
	"UPDATE runs SET uuid = lower(hex(randomblob(4))) || '-' || lower(hex(randomblob(2))) || '-4'"
	" || substr(lower(hex(randomblob(2))), 2) || '-' || substr('89ab', 1 + abs(random() % 4), 1)"
	" || substr(lower(hex(randomblob(2))), 2) || '-' || lower(hex(randomblob(6)));"
	"CREATE UNIQUE INDEX runs_uuid ON runs(uuid);"
	"DROP VIEW run_summary;"
	"CREATE VIEW run_summary AS"
	" SELECT id AS run_id, wheel, started_at, source, sample_rate, block, window, accepted, rejected,"
	" stored_at, stand, uuid FROM runs;";

/* migrations[v] takes a database from user_version v to v + 1 */
static const char *const migrations[SCHEMA_VERSION] = { schema_v1, schema_v2, schema_v3,
							       schema_v4, schema_v5, schema_v6,
							       schema_v7, schema_v8, schema_v9,
							       schema_v10, schema_v11 };

const char *schema_migration(int from)
{
	return from >= 0 && from < SCHEMA_VERSION ? migrations[from] : NULL;
}
