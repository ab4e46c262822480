/*
 * cfg_check.c - the configuration's validation (see cfg.h): what no single
 * key can say alone, checked once the file is read: the channels, the
 * trigger channel, the block against the pretrigger, fmax against the
 * rate, the paths; and the system's side (cfg_check_system). Every
 * message names the file, the line and the key.
 */
#include "cfg.h"
#include "cfg_int.h"
#include "log.h"
#include "pgstore.h"

#include <errno.h>
#include <grp.h>
#include <stdio.h>
#include <string.h>

int cfg_int_fail_key(const struct cfg *c, const char *sec, const char *key, const char *msg)
{
	int ki = cfg_int_key_index(sec, key);
	int line = ki >= 0 ? c->set_line[ki] : 0;

	if (line > 0)
		log_err("%s:%d: [%s] %s: %s", c->origin, line, sec, key, msg);
	else
		log_err("%s: [%s] %s: %s", c->origin, sec, key, msg);
	return -EINVAL;
}

/* The channels: each with its index and sensitivity, indices distinct, one force channel at most. */
static int check_channels(struct cfg *c)
{
	int naccel = 0;

	if (c->nch == 0) {
		log_err("%s: no [channel NAME] section", c->origin);
		return -EINVAL;
	}
	c->force_ch = -1;
	for (size_t i = 0; i < c->nch; i++) {
		const struct cfg_channel *ch = &c->ch[i];

		if (ch->index < 0) {
			log_err("%s:%d: [channel %s] index: missing", c->origin, ch->line, ch->name);
			return -EINVAL;
		}
		if (!(ch->sensitivity > 0)) {
			log_err("%s:%d: [channel %s]: needs sensitivity_mv_g (accelerometer) or "
				"sensitivity_mv_n (hammer)", c->origin, ch->line, ch->name);
			return -EINVAL;
		}
		for (size_t j = 0; j < i; j++)
			if (c->ch[j].index == ch->index) {
				log_err("%s:%d: [channel %s] index: %d is already used by [channel %s]",
					c->origin, ch->line, ch->name, ch->index, c->ch[j].name);
				return -EINVAL;
			}
		if (ch->kind == CFG_CHAN_FORCE) {
			if (c->force_ch >= 0) {
				log_err("%s:%d: [channel %s]: only one force channel is allowed ([channel %s] is one)",
					c->origin, ch->line, ch->name, c->ch[c->force_ch].name);
				return -EINVAL;
			}
			c->force_ch = (int)i;
		} else {
			naccel++;
		}
	}
	if (naccel == 0) {
		log_err("%s: no accelerometer channel (sensitivity_mv_g)", c->origin);
		return -EINVAL;
	}
	return 0;
}

int cfg_finish(struct cfg *c)
{
	char msg[256];
	double fs = c->acq.sample_rate;

	if (check_channels(c) < 0)
		return -EINVAL;
	if (c->sync.url[0] != '\0' && pgstore_check_url(c->sync.url, msg, sizeof(msg)) < 0)
		return cfg_int_fail_key(c, "sync", "url", msg);

	/* trigger channel: explicit, else the force channel, else radial, else the first */
	if (c->trig.channel[0] != '\0') {
		c->trig.ch = cfg_find_channel(c, c->trig.channel);
		if (c->trig.ch < 0) {
			snprintf(msg, sizeof(msg), "no channel named '%s'", c->trig.channel);
			return cfg_int_fail_key(c, "trigger", "channel", msg);
		}
	} else if (c->force_ch >= 0) {
		c->trig.ch = c->force_ch;
	} else {
		c->trig.ch = cfg_find_channel(c, "radial");
		if (c->trig.ch < 0)
			c->trig.ch = 0;
	}

	if (c->an.block % 2) {
		snprintf(msg, sizeof(msg), "%zu must be even", c->an.block);
		return cfg_int_fail_key(c, "analysis", "block", msg);
	}
	if (c->an.block * c->nch > CFG_MAX_SAMPLES) {
		snprintf(msg, sizeof(msg), "%zu frames x %zu channels is %zu samples a record, more than "
			 "%u (the pipeline would need about %zu MiB): a shorter block, or fewer channels",
			 c->an.block, c->nch, c->an.block * c->nch, CFG_MAX_SAMPLES,
			 c->an.block * c->nch * CFG_BYTES_PER_SAMPLE >> 20);
		return cfg_int_fail_key(c, "analysis", "block", msg);
	}
	if (c->trig.pretrigger * fs >= (double)c->an.block / 2) {
		snprintf(msg, sizeof(msg), "%g s is %.0f frames, more than half the block (%zu frames)",
			 c->trig.pretrigger, c->trig.pretrigger * fs, c->an.block);
		return cfg_int_fail_key(c, "trigger", "pretrigger", msg);
	}
	if (c->an.fmax > fs / 2 && c->set_line[cfg_int_key_index("analysis", "fmax")] == 0) {
		/* fmax is the default: the rate is what was set too low */
		snprintf(msg, sizeof(msg), "%g Hz: its Nyquist frequency %g Hz is below [analysis] fmax "
			 "(%g Hz by default)", fs, fs / 2, c->an.fmax);
		return cfg_int_fail_key(c, "acquisition", "sample_rate", msg);
	}
	if (c->an.fmax > fs / 2) {
		snprintf(msg, sizeof(msg), "%g Hz is above the Nyquist frequency %g Hz", c->an.fmax, fs / 2);
		return cfg_int_fail_key(c, "analysis", "fmax", msg);
	}
	if (c->an.fmin >= c->an.fmax) {
		snprintf(msg, sizeof(msg), "%g Hz must be below fmax (%g Hz)", c->an.fmin, c->an.fmax);
		return cfg_int_fail_key(c, "analysis", "fmin", msg);
	}
	/* an empty path would be SQLite's private temporary database, or no file at all */
	if (c->store.db[0] == '\0')
		return cfg_int_fail_key(c, "store", "db", "must not be empty");
	if (c->daemon.socket[0] == '\0')
		return cfg_int_fail_key(c, "daemon", "socket", "must not be empty");
	if (c->daemon.record_dir[0] == '\0')
		return cfg_int_fail_key(c, "daemon", "record_dir", "must not be empty");
	if (strcmp(c->acq.driver, "iio") == 0 && c->acq.uri[0] == '\0')
		return cfg_int_fail_key(c, "acquisition", "uri", "driver = iio needs a uri (local:, ip:HOST, usb:...)");
	return 0;
}

int cfg_check_system(const struct cfg *c)
{
	char msg[300];

	if (c->daemon.socket_group[0] != '\0' && getgrnam(c->daemon.socket_group) == NULL) {
		snprintf(msg, sizeof(msg), "no group named '%.64s' on this system", c->daemon.socket_group);
		return cfg_int_fail_key(c, "daemon", "socket_group", msg);
	}
	return 0;
}


int cfg_check_session(const struct cfg *c)
{
	if (strcmp(c->acq.driver, "replay") == 0 && c->acq.file[0] == '\0') {
		cfg_int_fail_key(c, "acquisition", "driver", "replay, with no [acquisition] file: a session "
				 "has nothing to read (name the file, or driver = iio with its uri and device)");
		return -ENODATA;
	}
	if (strcmp(c->acq.driver, "iio") == 0 && c->acq.device[0] == '\0') {
		cfg_int_fail_key(c, "acquisition", "device", "needed with driver = iio: the IIO device's "
				 "name or id, as `iio_info -u URI` lists them");
		return -ENODATA;
	}
	if (strcmp(c->acq.driver, "replay") == 0 && c->daemon.record) {
		cfg_int_fail_key(c, "daemon", "record", "on, with driver = replay: a replayed session is "
				 "not recorded (the file is its recording; record = off)");
		return -ENODATA;
	}
	return 0;
}
