//! A long generated serial chain, shared by the CLI tests and the dynamics bench.

/// A generated serial chain of `n` revolute joints with cycling axes.
pub fn long_chain_urdf(n: usize) -> String {
    let axes = ["0 0 1", "0 1 0", "1 0 0"];
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"long\">\n<link name=\"link0\"/>\n");
    for i in 1..=n {
        s += &format!(
            "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"link{}\"/><child link=\"link{i}\"/>\
             <origin xyz=\"0 0.05 0.1\" rpy=\"0.1 0 0.2\"/><axis xyz=\"{}\"/>\
             <limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/></joint>\n\
             <link name=\"link{i}\"><inertial><origin xyz=\"0 0 0.05\"/><mass value=\"{}\"/>\
             <inertia ixx=\"0.01\" iyy=\"0.012\" izz=\"0.008\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>\n",
            i - 1,
            axes[i % 3],
            1.0 + 0.01 * i as f64
        );
    }
    s + "</robot>\n"
}
