/*
 * The FMI 3.0 build's table (fmi3_shim.h): the instantiationToken and every variable's type and value
 * reference, written at build time from the FMU's modelDescription.xml (comanip.orchestrator.fmu_build
 * fmi3_table), so that the shim can check fmi3InstantiateCoSimulation's token and every Get/Set's value
 * references without reading XML in C.  An FMU without it (another build) is served without those checks.
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3_shim.h"

const char *const VTYPE_NAMES[N_VTYPES] = {"Float32", "Float64", "Int8",  "UInt8",   "Int16",  "UInt16", "Int32",
                                           "UInt32",  "Int64",   "UInt64", "Boolean", "String", "Binary", "Clock"};

typedef struct {
    uint32_t vr;
    int type;
    char *name;
} Var3;

struct Table3 {
    char token[256];
    Var3 *vars; /* sorted by value reference */
    size_t n, room;
};

static int by_vr(const void *a, const void *b)
{
    uint32_t x = ((const Var3 *)a)->vr, y = ((const Var3 *)b)->vr;
    return x < y ? -1 : x > y;
}

void free_table3(Table3 *t)
{
    if (t == NULL) {
        return;
    }
    for (size_t i = 0; i < t->n; ++i) {
        free(t->vars[i].name);
    }
    free(t->vars);
    free(t);
}

const char *table3_token(const Table3 *t) { return t != NULL ? t->token : ""; }

static int type_named(const char *word)
{
    for (int i = 0; i < N_VTYPES; ++i) {
        if (strcmp(word, VTYPE_NAMES[i]) == 0) {
            return i;
        }
    }
    return -1;
}

static int add_var(Table3 *t, int type, uint32_t vr, const char *name)
{
    if (t->n == t->room) {
        size_t room = t->room ? 2 * t->room : 64;
        Var3 *grown = (Var3 *)realloc(t->vars, room * sizeof *grown);
        if (grown == NULL) {
            return 0;
        }
        t->vars = grown;
        t->room = room;
    }
    char *copy = strdup(name);
    if (copy == NULL) {
        return 0;
    }
    t->vars[t->n++] = (Var3){vr, type, copy};
    return 1;
}

Table3 *load_table3(const char *resources_dir)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/comanip_fmi3_table.txt", resources_dir);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        return NULL;
    }
    Table3 *t = (Table3 *)calloc(1, sizeof(Table3));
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
        if (strcmp(word, "token") == 0) {
            snprintf(t->token, sizeof t->token, "%s", rest ? rest : "");
            continue;
        }
        int type = type_named(word);
        char *number = rest ? strsep(&rest, " ") : NULL;
        char *end = NULL;
        unsigned long long vr = number ? strtoull(number, &end, 10) : 0;
        if (type < 0 || number == NULL || end == number || *end != '\0' || vr > 0xFFFFFFFFull) {
            ok = 0; /* a table this shim cannot read: no table at all, rather than half of one */
            break;
        }
        ok = add_var(t, type, (uint32_t)vr, rest ? rest : "");
    }
    free(line);
    fclose(f);
    if (!ok) {
        free_table3(t);
        return NULL;
    }
    if (t->n > 0) {
        qsort(t->vars, t->n, sizeof(Var3), by_vr);
    }
    return t;
}

int table3_find(const Table3 *t, uint32_t vr, const char **name)
{
    if (t == NULL || t->n == 0) {
        return -1;
    }
    Var3 key = {vr, 0, NULL};
    const Var3 *v = (const Var3 *)bsearch(&key, t->vars, t->n, sizeof key, by_vr);
    if (v == NULL) {
        return -1;
    }
    if (name != NULL) {
        *name = v->name;
    }
    return v->type;
}
