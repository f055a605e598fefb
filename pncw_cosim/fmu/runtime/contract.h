/* The contract between the C runtime and its Python half, written once.
 *
 * resources/bootstrap.py defines instantiate(resources, instance_name, guid,
 * model_identifier, logging_on, visible), all str but the two ints, which returns one
 * Adapter (pncw_cosim/fmu/native.py) per FMU instance. The C side then calls only the
 * Adapter's methods below, each with a tuple of positional arguments, and reads two of its
 * attributes. tests/test_runtime_contract.py checks native.py against this file.
 *
 * Every method returns an fmi2Status code, LOG_PENDING added while messages wait for
 * take_log, or a tuple (status, value) where the table says so; none raises (a Python
 * exception would become fmi2Error with its message logged). Arrays are memoryviews of the
 * host's own buffers: references as unsigned 32-bit ints, reals as doubles, integers and
 * booleans as C ints; a writable view for the results of a get.
 */
#ifndef PNCW_CONTRACT_H
#define PNCW_CONTRACT_H

#define PNCW_LOG_PENDING           0x100 /* added to a status while take_log has messages */
#define PNCW_INSTANTIATE_ARGUMENTS 6     /* bootstrap.instantiate's parameters */

/* X(id, method name, parameter count, "the arguments", "what it returns") */
#define PNCW_ADAPTER_METHODS(X)                                                                \
    X(M_SET_DEBUG_LOGGING, "set_debug_logging", 2, "(logging_on: int, categories: list[str])", \
      "status")                                                                                \
    X(M_SETUP_EXPERIMENT, "setup_experiment", 5,                                               \
      "(tolerance_defined: int, tolerance: float, start: float, stop_defined: int, "           \
      "stop: float)",                                                                          \
      "status")                                                                                \
    X(M_ENTER_INIT, "enter_initialization_mode", 0, "()", "status")                            \
    X(M_EXIT_INIT, "exit_initialization_mode", 0, "()", "status")                              \
    X(M_TERMINATE, "terminate", 0, "()", "status")                                             \
    X(M_RESET, "reset", 0, "()", "status")                                                     \
    X(M_GET_INTEGER, "get_integer", 2, "(vrs: view of uint32, out: writable view of int)",     \
      "status")                                                                                \
    X(M_GET_BOOLEAN, "get_boolean", 2, "(vrs: view of uint32, out: writable view of int)",     \
      "status")                                                                                \
    X(M_GET_STRING, "get_string", 1, "(vrs: view of uint32)",                                  \
      "status; the UTF-8 bytes of each value in the attribute strings")                        \
    X(M_SET_INTEGER, "set_integer", 2, "(vrs: view of uint32, values: view of int)", "status") \
    X(M_SET_BOOLEAN, "set_boolean", 2, "(vrs: view of uint32, values: view of int)", "status") \
    X(M_SET_STRING, "set_string", 2, "(vrs: view of uint32, values: list[str])", "status")     \
    X(M_DO_STEP, "do_step", 3, "(time: float, step: float, no_set_prior: int)", "status")      \
    X(M_GET_STATE, "get_state", 0, "()", "(status, key: int)")                                 \
    X(M_UPDATE_STATE, "update_state", 1, "(key: int)", "status")                               \
    X(M_SET_STATE, "set_state", 1, "(key: int)", "status")                                     \
    X(M_FREE_STATE, "free_state", 1, "(key: int)", "status")                                   \
    X(M_SERIALIZE_STATE, "serialize_state", 1, "(key: int)", "(status, data: bytes)")          \
    X(M_DESERIALIZE_STATE, "deserialize_state", 1, "(data: bytes)", "(status, key: int)")      \
    X(M_REAL_STATUS, "real_status", 1, "(kind: int)", "(status, time: float)")                 \
    X(M_TAKE_LOG, "take_log", 0, "()", "list of (status: int, category: str, text: str)")      \
    X(M_REAL_PLAN, "real_plan", 2, "(vrs: view of uint32, call: 'get' or 'set')",              \
      "a callable plan(values: view of double), writable for 'get', returning a status")       \
    X(M_FREE_INSTANCE, "free_instance", 0, "()", "status")

/* X(attribute name, "what it holds"): read once after instantiate, and after get_string */
#define PNCW_ADAPTER_ATTRIBUTES(X)                                                   \
    X("n_variables", "int: the FMU's variable count (a larger nvr is refused in C)") \
    X("strings", "list[bytes]: get_string's results")

#define PNCW_METHOD_ID(id, name, n, args, returns) id,
enum { PNCW_ADAPTER_METHODS(PNCW_METHOD_ID) M_COUNT };
#undef PNCW_METHOD_ID

#endif
