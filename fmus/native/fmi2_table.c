/*
 * The build's table: resources/comanip_fmi2_table.txt, written by comanip.orchestrator.fmu_build
 * from the FMU's modelDescription.xml:
 *
 *   guid <GUID>
 *   <Real|Integer|Boolean|String> <valueReference> <name>      one line per variable
 *
 * (an Enumeration counts as Integer).  With it fmi2Instantiate checks the host's fmuGUID
 * (pythonfmu's wrapper never reads it), and every fmi2Get<Type>/fmi2Set<Type> that pythonfmu
 * would serve checks its value references first: pythonfmu turns the KeyError or TypeError of
 * an unknown one into fmi2Fatal, and its handle_py_exception then also drops the instance's
 * references (a few such calls crash the host); it passes a value reference of 2^31 or more
 * to Python as a negative number (Py_BuildValue "i").  Refused here: fmi2Error, a message
 * naming the value reference (and the variable, if it has another type), nothing forwarded.
 * The table is written at build time because the GUID is only known then, and because it is
 * simpler than reading XML in C.  An FMU without it (another build) is served as before.
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_shim.h"

static const char *const TYPE_NAMES[N_TYPES] = {"Real", "Integer", "Boolean", "String"};
static const char *const TYPE_ARTICLES[N_TYPES] = {"a Real", "an Integer", "a Boolean", "a String"};

typedef struct {
    fmi2ValueReference vr;
    char *name;
} Entry;

struct Table {
    char guid[128];
    Entry *entries[N_TYPES]; /* sorted by value reference */
    size_t n[N_TYPES], room[N_TYPES];
};

static int compare_entries(const void *a, const void *b)
{
    fmi2ValueReference x = ((const Entry *)a)->vr, y = ((const Entry *)b)->vr;
    return x < y ? -1 : x > y;
}

void free_table(Table *t)
{
    if (t == NULL) {
        return;
    }
    for (int i = 0; i < N_TYPES; ++i) {
        for (size_t j = 0; j < t->n[i]; ++j) {
            free(t->entries[i][j].name);
        }
        free(t->entries[i]);
    }
    free(t);
}

const char *table_guid(const Table *t) { return t != NULL ? t->guid : ""; }

static int type_of(const char *word)
{
    for (int i = 0; i < N_TYPES; ++i) {
        if (strcmp(word, TYPE_NAMES[i]) == 0) {
            return i;
        }
    }
    return -1;
}

static int add_entry(Table *t, int type, fmi2ValueReference vr, const char *name)
{
    if (t->n[type] == t->room[type]) {
        size_t room = t->room[type] ? 2 * t->room[type] : 32;
        Entry *grown = (Entry *)realloc(t->entries[type], room * sizeof *grown);
        if (grown == NULL) {
            return 0;
        }
        t->entries[type] = grown;
        t->room[type] = room;
    }
    char *copy = strdup(name);
    if (copy == NULL) {
        return 0;
    }
    t->entries[type][t->n[type]++] = (Entry){vr, copy};
    return 1;
}

Table *load_table(const char *resources_dir)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/comanip_fmi2_table.txt", resources_dir);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        return NULL;
    }
    Table *t = (Table *)calloc(1, sizeof(Table));
    char *line = NULL;
    size_t cap = 0;
    int ok = t != NULL;
    while (ok && getline(&line, &cap, f) > 0) {
        line[strcspn(line, "\r\n")] = '\0';
        char *rest = line;
        char *word = strsep(&rest, " ");
        if (word[0] == '\0' || word[0] == '#') {
            continue;
        }
        if (strcmp(word, "guid") == 0) {
            snprintf(t->guid, sizeof t->guid, "%s", rest ? rest : "");
            continue;
        }
        int type = type_of(word);
        char *number = rest ? strsep(&rest, " ") : NULL;
        char *end = NULL;
        unsigned long vr = number ? strtoul(number, &end, 10) : 0;
        if (type < 0 || number == NULL || end == number || *end != '\0' || vr > 0xFFFFFFFFul) {
            ok = 0; /* a table this shim cannot read: no table at all, rather than half of one */
            break;
        }
        ok = add_entry(t, type, (fmi2ValueReference)vr, rest ? rest : "");
    }
    free(line);
    fclose(f);
    if (!ok) {
        free_table(t);
        return NULL;
    }
    for (int i = 0; i < N_TYPES; ++i) {
        if (t->n[i] > 0) {
            qsort(t->entries[i], t->n[i], sizeof(Entry), compare_entries);
        }
    }
    return t;
}

static const Entry *find(const Table *t, int type, fmi2ValueReference vr)
{
    Entry key = {vr, NULL};
    return t->n[type] ? (const Entry *)bsearch(&key, t->entries[type], t->n[type], sizeof key, compare_entries)
                      : NULL;
}

int known_refs(Shim *s, int type, const fmi2ValueReference vr[], size_t n, const void *values, const char *fn,
               const char *what)
{
    if (n == 0) {
        return 1;
    }
    if (vr == NULL || values == NULL) {
        shim_refuse(s, FAULT_CALL, "%s: %s is NULL for %zu variables; nothing was %s", fn,
                    vr == NULL ? "vr[]" : "value[]", n, what);
        return 0;
    }
    if (s->table == NULL) {
        return 1; /* no table: the slave checks (an unknown reference is then pythonfmu's fmi2Fatal) */
    }
    for (size_t i = 0; i < n; ++i) {
        if (find(s->table, type, vr[i]) != NULL) {
            continue;
        }
        for (int other = 0; other < N_TYPES; ++other) {
            const Entry *e = other != type ? find(s->table, other, vr[i]) : NULL;
            if (e != NULL) {
                shim_refuse(s, FAULT_CALL, "%s: %s (valueReference %u, vr[%zu]) is %s, not %s; nothing was %s", fn,
                            e->name, (unsigned)vr[i], i, TYPE_ARTICLES[other], TYPE_ARTICLES[type], what);
                return 0;
            }
        }
        shim_refuse(s, FAULT_CALL, "%s: no variable has valueReference %u (vr[%zu]); nothing was %s", fn,
                    (unsigned)vr[i], i, what);
        return 0;
    }
    return 1;
}
