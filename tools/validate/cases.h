// The validation cases, one file each (case_NAME.c), registered in validate.c's table through
// HSPH_VALIDATION_CASE_LIST: to add a case, declare it here and add it to the list.
#ifndef HSPH_VALIDATE_CASES_H
#define HSPH_VALIDATE_CASES_H

#include "validate.h"

extern const hsph_validation_case hsph_validation_case_poiseuille;
extern const hsph_validation_case hsph_validation_case_hagen_poiseuille;
extern const hsph_validation_case hsph_validation_case_womersley;
extern const hsph_validation_case hsph_validation_case_taylor_green;
extern const hsph_validation_case hsph_validation_case_lame;
extern const hsph_validation_case hsph_validation_case_moens_korteweg;
extern const hsph_validation_case hsph_validation_case_sphere_drag;

#define HSPH_VALIDATION_CASE_LIST \
	&hsph_validation_case_poiseuille, \
	&hsph_validation_case_hagen_poiseuille, \
	&hsph_validation_case_womersley, \
	&hsph_validation_case_taylor_green, \
	&hsph_validation_case_lame, \
	&hsph_validation_case_moens_korteweg, \
	&hsph_validation_case_sphere_drag, \
	NULL

#endif
