/*
 * quantity.c - the stored quantities (see quantity.h).
 */
#include "quantity.h"

#include <string.h>

#define UFF_DISPLACEMENT 8
#define UFF_ACCELERATION 12
#define UFF_FORCE 13

static const struct quantity table[QUANTITY_COUNT] = {
	{ QUANTITY_ACCELERATION, "acceleration_spectrum", "(m/s^2)/Hz", false, 12, UFF_ACCELERATION,
	  "Acceleration", "m/s^2/Hz", "acceleration spectrum" },	/* the stored unit, per Hz */
	{ QUANTITY_FORCE, "force_spectrum", "N/Hz", false, 12, UFF_FORCE, "Force", "N/Hz",
	  "force spectrum" },
	{ QUANTITY_ACCELERANCE_H1, "accelerance_h1", "(m/s^2)/N", true, 4, UFF_ACCELERATION,
	  "Acceleration", "m/s^2", "accelerance H1" },
	{ QUANTITY_ACCELERANCE_H2, "accelerance_h2", "(m/s^2)/N", true, 4, UFF_ACCELERATION,
	  "Acceleration", "m/s^2", "accelerance H2" },
	{ QUANTITY_RECEPTANCE_H1, "receptance_h1", "m/N", true, 4, UFF_DISPLACEMENT,
	  "Displacement", "m", "receptance H1" },
};

const struct quantity *quantity_get(enum quantity_id id)
{
	return &table[id];
}

const struct quantity *quantity_find(const char *name)
{
	for (size_t i = 0; name && i < QUANTITY_COUNT; i++)
		if (strcmp(name, table[i].name) == 0)
			return &table[i];
	return NULL;
}
